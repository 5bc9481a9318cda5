//! Quick timing note for issue #6 (not a benchmark; `make bench` is that):
//! median time of one QP and of one SQP solve at N = 5, 20, 100 on both QP paths.
//!
//! `cargo run --release -p controller --example qp_timing`

use controller::nmpc::qp::{ClarabelQp, QpSolution};
use controller::nmpc::riccati::RiccatiQp;
use controller::nmpc::{Nmpc, NmpcSettings, QpSolverKind};
use controller::planner::{DockMotion, DockingPlan, PlannerSettings};
use controller::{State, Thrust, Uuv};
use std::time::Instant;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p) as usize]
}

/// Closed loop along the Case I reference with exact feedback; SQP solve times (us).
fn sqp_times(
    plan: &DockingPlan,
    settings: NmpcSettings,
    ticks: usize,
) -> (Vec<f64>, Nmpc, f64, f64) {
    let uuv = Uuv::default();
    let mut nmpc = Nmpc::new(settings, uuv.clone()).unwrap();
    let mut x = plan.reference(2.0);
    x[0] += 0.02;
    let mut u = Thrust::zeros();
    let mut times = Vec::with_capacity(ticks);
    let (mut its, mut qp_its) = (0usize, 0u64);
    for tick in 0..ticks {
        let t = 2.0 + 0.01 * tick as f64;
        nmpc.sample_references(t, |s| plan.reference(s));
        let t0 = Instant::now();
        let info = nmpc.solve(&x, &u, 1).unwrap();
        its += info.iterations;
        qp_its += info.qp_iterations as u64;
        times.push(t0.elapsed().as_secs_f64() * 1e6);
        u = nmpc.planned_thrust()[0];
        x = uuv.rk4(&x, &u, &controller::Wrench::zeros(), 0.01);
    }
    let per = its as f64 / ticks as f64;
    (times, nmpc, per, qp_its as f64 / its as f64)
}

fn main() {
    let plan = DockingPlan::plan(
        &PlannerSettings::default(),
        &State::zeros(),
        &DockMotion::default(),
    )
    .unwrap();
    println!("| N | path | QP median us | SQP median us | SQP p99 us | RTI median us | SQP iters/solve | IPM iters/QP |");
    println!("|---|---|---|---|---|---|---|---|");
    for n in [5, 20, 100] {
        for solver in [QpSolverKind::Riccati, QpSolverKind::Clarabel] {
            let settings = NmpcSettings {
                horizon: n,
                qp_solver: solver,
                ..Default::default()
            };
            let ticks = 300;
            let (mut sqp, nmpc, its, qp_its) = sqp_times(&plan, settings.clone(), ticks);
            let mut rti = sqp_times(
                &plan,
                NmpcSettings {
                    rti: true,
                    ..settings.clone()
                },
                ticks,
            )
            .0;
            // One QP: the last linearisation of the closed loop, solved repeatedly.
            let (data, _) = nmpc.last_qp();
            let data = data.clone();
            let mut sol = QpSolution::new(n);
            let mut qp = Vec::new();
            match solver {
                QpSolverKind::Riccati => {
                    let mut r = RiccatiQp::new(&settings);
                    for _ in 0..200 {
                        let t0 = Instant::now();
                        assert!(r.solve(&data, &mut sol).solved());
                        qp.push(t0.elapsed().as_secs_f64() * 1e6);
                    }
                }
                QpSolverKind::Clarabel => {
                    let mut c = ClarabelQp::new(&settings);
                    c.setup(&data).unwrap();
                    for _ in 0..200 {
                        let t0 = Instant::now();
                        assert!(c.solve(&data, &mut sol).solved());
                        qp.push(t0.elapsed().as_secs_f64() * 1e6);
                    }
                }
            }
            let skip = 20;
            println!(
                "| {n} | {solver:?} | {:.0} | {:.0} | {:.0} | {:.0} | {its:.1} | {qp_its:.1} |",
                median(&mut qp),
                median(&mut sqp[skip..]),
                percentile(&mut sqp[skip..], 0.99),
                median(&mut rti[skip..]),
            );
        }
    }
}
