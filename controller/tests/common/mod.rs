//! Helpers shared by the integration tests.

use controller::planner::{DockMotion, DockingPlan, PlannerSettings};
use controller::State;

/// Case I's docking plan (its references): the default planner, from rest at
/// the origin, to the default dock motion.
pub fn case_one_plan() -> DockingPlan {
    DockingPlan::plan(
        &PlannerSettings::default(),
        &State::zeros(),
        &DockMotion::default(),
    )
    .unwrap()
}
