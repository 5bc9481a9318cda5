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

/// A start state off Case I's reference at `t`: 2 cm ahead in x and 5 cm/s
/// slower in surge, so that each solve has a step to take.
// (Not every test file that shares this module uses it.)
#[allow(dead_code)]
pub fn off_reference(plan: &DockingPlan, t: f64) -> State {
    let mut x = plan.reference(t);
    x[0] += 0.02;
    x[4] -= 0.05;
    x
}
