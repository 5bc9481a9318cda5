//! Plan SPEC §9's Case I docking reference and print its figures and the time
//! one `DockingPlan::plan` call takes (a benchmark, not a test):
//! `cargo run --release -p controller --example plan_case_i`.

use controller::planner::{DockMotion, DockingPlan, PlannerSettings};
use controller::State;
use std::time::Instant;

fn main() -> Result<(), controller::Error> {
    let settings = PlannerSettings::default();
    let dock = DockMotion::default();
    let x0 = State::zeros();
    let plan = DockingPlan::plan(&settings, &x0, &dock)?;
    println!("{:#?}", plan.summary());
    println!(
        "snap cost per DOF [x, y, z, psi]: {:?}",
        plan.snap_cost_per_dof()
    );

    let runs = 50;
    let start = Instant::now();
    for _ in 0..runs {
        std::hint::black_box(DockingPlan::plan(&settings, &x0, &dock)?);
    }
    let per_plan = start.elapsed().as_secs_f64() / runs as f64;
    println!("plan(): {:.3} ms per call (mean of {runs})", per_plan * 1e3);

    let evals = 100_000;
    let start = Instant::now();
    let mut acc = 0.0;
    for i in 0..evals {
        let t = 20.0 * i as f64 / evals as f64;
        acc += plan.reference(t)[0] + plan.reference_derivative(t)[4];
    }
    let per_eval = start.elapsed().as_secs_f64() / evals as f64;
    println!(
        "reference + reference_derivative: {:.3} us per pair ({acc:.3})",
        per_eval * 1e6
    );

    // Shortest feasible docking time on a 0.25 s grid.
    let mut td = 4.0;
    while td <= 15.0 {
        let s = PlannerSettings {
            td,
            ..settings.clone()
        };
        if DockingPlan::plan(&s, &x0, &dock).is_ok() {
            println!("shortest feasible td on a 0.25 s grid: {td} s");
            break;
        }
        td += 0.25;
    }
    Ok(())
}
