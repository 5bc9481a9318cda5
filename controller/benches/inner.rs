//! Inner pieces of the controller, timed alone (issue #6): the RK4 step with its
//! Jacobians, the RK4 step's transposed-Jacobian product (an adjoint iteration's
//! per-stage work), one linearisation of the horizon, one QP (Clarabel, set up once,
//! data updated in place), one SQP iteration (an RTI solve: rollout, linearisation,
//! QP, line search) and a planner solve. Plain harness (`harness = false`): each piece runs in batches
//! and the median batch time per call is reported, in microseconds, as one JSON
//! document on stdout. `make bench` stores it in `target/bench/summary.json`.
//!
//! `cargo bench -p controller --bench inner`

use controller::model::{InputJacobian, State, StateJacobian};
use controller::nmpc::qp::{ClarabelQp, Linearization, QpData, QpSolution};
use controller::nmpc::riccati::RiccatiQp;
use controller::nmpc::{Nmpc, NmpcSettings};
use controller::planner::{DockMotion, DockingPlan, PlannerSettings};
use controller::thrusters::{Thrust, Wrench};
use controller::Uuv;
use std::hint::black_box;
use std::time::Instant;

/// Median over `batches` of the mean time per call of a batch of `per_batch` calls, us.
fn time_us(batches: usize, per_batch: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..per_batch.min(10) {
        f();
    }
    let mut v: Vec<f64> = (0..batches)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..per_batch {
                f();
            }
            t.elapsed().as_secs_f64() * 1e6 / per_batch as f64
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// A tracking problem on the Case I reference at t = 2 s from a 2 mm offset.
fn setup(n: usize, rti: bool) -> (Nmpc, State) {
    let plan = DockingPlan::plan(
        &PlannerSettings::default(),
        &State::zeros(),
        &DockMotion::default(),
    )
    .expect("Case I plans");
    let settings = NmpcSettings {
        horizon: n,
        rti,
        ..Default::default()
    };
    let mut nmpc = Nmpc::new(settings, Uuv::default()).expect("valid settings");
    nmpc.sample_references(2.0, |s| plan.reference(s));
    let x0 = plan.reference(2.0) + State::from_element(2e-3);
    // Converge once so that the warm start below is a realistic one.
    nmpc.solve(&x0, &Thrust::zeros(), 0).expect("solves");
    (nmpc, x0)
}

fn main() {
    let model = Uuv::default();
    let x = State::from_column_slice(&[1.0, 2.0, 0.5, 0.3, 1.0, 0.2, 0.1, 0.05]);
    let u = Thrust::from_element(100.0);
    let mut out = serde_json::Map::new();
    let mut put = |k: &str, v: f64| {
        eprintln!("{k:32} {v:10.3} us");
        out.insert(k.to_string(), serde_json::json!(v));
    };
    put(
        "rk4_with_jacobians",
        time_us(51, 2000, || {
            black_box(model.rk4_with_jacobians(
                black_box(&x),
                black_box(&u),
                &Wrench::zeros(),
                0.01,
            ));
        }),
    );
    put(
        "rk4",
        time_us(51, 5000, || {
            black_box(model.rk4(black_box(&x), black_box(&u), &Wrench::zeros(), 0.01));
        }),
    );
    // What an adjoint iteration computes per stage instead of the Jacobians.
    let v = State::from_element(1.0);
    put(
        "rk4_vjp",
        time_us(51, 2000, || {
            black_box(model.rk4_vjp(
                black_box(&x),
                black_box(&u),
                &Wrench::zeros(),
                0.01,
                black_box(&v),
            ));
        }),
    );
    for n in [5usize, 20, 100] {
        let (mut nmpc, x0) = setup(n, false);
        let xs = nmpc.predicted_states().to_vec();
        let us = nmpc.planned_thrust().to_vec();
        let refs = nmpc.references_mut().to_vec();
        let mut a = vec![StateJacobian::zeros(); n];
        let mut b = vec![InputJacobian::zeros(); n];
        let mut defects = vec![State::zeros(); n];
        let errors: Vec<State> = refs
            .iter()
            .zip(&xs)
            .map(|(r, x)| controller::frames::state_difference(r, x))
            .collect();
        put(
            &format!("linearize_horizon_n{n}"),
            time_us(31, 20, || {
                for k in 0..n {
                    let (f, ak, bk) =
                        model.rk4_with_jacobians(&xs[k], &us[k], &Wrench::zeros(), 0.01);
                    a[k] = ak;
                    b[k] = bk;
                    defects[k] = f - xs[k + 1];
                }
                black_box(&defects);
            }),
        );
        let settings = NmpcSettings {
            horizon: n,
            ..Default::default()
        };
        let zero = Thrust::zeros();
        let lin = Linearization {
            x0: &x0,
            xs: &xs,
            us: &us,
            errors: &errors,
            a: &a,
            b: &b,
            defects: &defects,
            u_prev: &zero,
            u_max: model.thrusters().u_max(),
            jacobians_kept: false,
        };
        let mut data = QpData::new(&settings);
        data.fill(&settings, &lin);
        let mut sol = QpSolution::new(n);
        let reps = if n >= 100 { 3 } else { 20 };
        let mut clarabel = ClarabelQp::new(&settings);
        clarabel.setup(&data).expect("QP sets up");
        put(
            &format!("qp_clarabel_n{n}"),
            time_us(15, reps, || {
                black_box(clarabel.solve(&data, &mut sol));
            }),
        );
        let mut riccati = RiccatiQp::new(&settings);
        put(
            &format!("qp_riccati_n{n}"),
            time_us(15, reps, || {
                black_box(riccati.solve(&data, &mut sol));
            }),
        );
        let (mut rti, x0) = setup(n, true);
        put(
            &format!("sqp_iteration_rti_solve_n{n}"),
            time_us(15, reps, || {
                black_box(rti.solve(&x0, &zero, 0).expect("solves"));
            }),
        );
    }
    put(
        "planner_case1",
        time_us(11, 3, || {
            black_box(
                DockingPlan::plan(
                    &PlannerSettings::default(),
                    &State::zeros(),
                    &DockMotion::default(),
                )
                .expect("plans"),
            );
        }),
    );
    println!("{}", serde_json::Value::Object(out));
}
