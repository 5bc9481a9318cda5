//! The replay problem of one horizon: identical data for every tool.

use crate::{everywhere, nmpc_settings, Args};
use controller::frames::state_difference;
use controller::model::State;
use controller::nmpc::Nmpc;
use controller::planner::{DockMotion, DockingPlan, PlannerSettings};
use controller::thrusters::{Thrust, Wrench};
use controller::Uuv;
use serde_json::{json, Value};

/// Initial offset from the reference at t0: 2 mm / 2 mrad in pose, 1 cm/s and
/// 0.5 deg/s in velocity. Small enough that the terminal set is reachable at
/// N = 5 after a few ticks, large enough that the first solves have work to do.
pub const OFFSET: [f64; 8] = [2e-3, -2e-3, 2e-3, 2e-3, 1e-2, -1e-2, 1e-2, 1e-2];

/// The Case I docking reference (SPEC §9): UUV from rest at the origin.
pub fn case1_plan() -> Result<DockingPlan, String> {
    DockingPlan::plan(
        &PlannerSettings::default(),
        &State::zeros(),
        &DockMotion::default(),
    )
    .map_err(|e| e.to_string())
}

fn vec8(x: &State) -> Vec<f64> {
    x.iter().copied().collect()
}

/// The OCP's data, as the peers must write it (SPEC §2, §3, §5).
pub fn ocp_data(model: &Uuv, settings: &controller::nmpc::NmpcSettings) -> Value {
    let p = model.params();
    let theta = model.thrusters().theta();
    let theta_rows: Vec<Vec<f64>> = (0..4)
        .map(|i| (0..6).map(|j| theta[(i, j)]).collect())
        .collect();
    json!({
        "dt": settings.dt,
        "q": settings.q, "r": settings.r, "p": settings.p,
        "u_max": model.thrusters().u_max(),
        "velocity_bounds": settings.velocity_bounds,
        "terminal_eps2": settings.terminal_eps2,
        "terminal_slack_linear": settings.terminal_slack_linear,
        "terminal_slack_quadratic": settings.terminal_slack_quadratic,
        "box_slack_linear": settings.box_slack_linear,
        "box_slack_quadratic": settings.box_slack_quadratic,
        "model": {
            "inertia": p.inertia(),
            "linear_damping": p.linear_damping(),
            "quadratic_damping": p.quadratic_damping(),
            "theta": theta_rows,
        },
    })
}

pub fn cmd_problem(args: &Args) -> Result<(), String> {
    let n: usize = args.get("n", 5)?;
    let count: usize = args.get("count", 220)?;
    let t0: f64 = args.get("t0", 2.0)?;
    let plan = case1_plan()?;
    let model = Uuv::default();
    let base = nmpc_settings(&[("horizon", json!(n))])?;
    let dt = base.dt;
    let u_max = model.thrusters().u_max();

    // The accuracy reference: our SQP run to a tight tolerance, every iteration
    // on fresh Jacobians (no adjoint iterations, whose accuracy it measures).
    let tight = nmpc_settings(&[
        ("horizon", json!(n)),
        ("kkt_tol", json!(1e-10)),
        ("max_iter", json!(100)),
        ("qp_tol", json!(1e-10)),
        everywhere("adjoint_iterations_min_horizon", false),
    ])?;
    let mut nmpc = Nmpc::new(tight.clone(), model.clone()).map_err(|e| e.to_string())?;
    let refs: Vec<State> = (0..count + n + 1)
        .map(|j| plan.reference(t0 + j as f64 * dt))
        .collect();
    let mut x = refs[0] + State::from(OFFSET);
    let mut u_prev = Thrust::zeros();
    let mut solves = Vec::with_capacity(count);
    let (mut term_active, mut box_active, mut sat_active, mut unconverged) = (0, 0, 0, 0);
    for i in 0..count {
        nmpc.references_mut().copy_from_slice(&refs[i..i + n + 1]);
        let info = nmpc
            .solve(&x, &u_prev, usize::from(i > 0))
            .map_err(|e| format!("reference solve {i} at N = {n}: {e}"))?;
        let us = nmpc.planned_thrust();
        let xs = nmpc.predicted_states();
        let e_n = state_difference(&refs[i + n], &xs[n]);
        let v_n = tight.terminal_value(&e_n);
        let terminal = v_n >= tight.terminal_eps2 * (1.0 - 1e-6);
        let vel_max = xs[1..]
            .iter()
            .map(|s| {
                (0..4)
                    .map(|c| s[4 + c].abs() / tight.velocity_bounds[c])
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        let boxed = vel_max >= 1.0 - 1e-6;
        let saturated = us.iter().any(|u| u.amax() >= u_max * (1.0 - 1e-6));
        term_active += usize::from(terminal);
        box_active += usize::from(boxed);
        sat_active += usize::from(saturated);
        unconverged += usize::from(!info.converged);
        solves.push(json!({
            "x0": vec8(&x),
            "u": us.iter().flat_map(|u| u.iter().copied()).collect::<Vec<f64>>(),
            "cost": info.cost,
            "iterations": info.iterations,
            "kkt": info.kkt,
            "converged": info.converged,
            "terminal_value": v_n,
            "terminal_active": terminal,
            "box_active": boxed,
            "thrust_saturated": saturated,
        }));
        u_prev = us[0];
        x = model.rk4(&x, &u_prev, &Wrench::zeros(), dt);
    }
    let mut doc = ocp_data(&model, &base);
    doc["n"] = json!(n);
    doc["count"] = json!(count);
    doc["t0"] = json!(t0);
    doc["offset"] = json!(OFFSET);
    doc["refs"] = json!(refs.iter().map(vec8).collect::<Vec<_>>());
    doc["reference_solver"] =
        json!("ours, kkt_tol 1e-10, qp_tol 1e-10, max_iter 100, no adjoint iterations");
    doc["activity"] = json!({
        "terminal_active": term_active, "box_active": box_active,
        "thrust_saturated": sat_active, "reference_unconverged": unconverged,
        "solves": count,
    });
    doc["solves"] = Value::Array(solves);
    let text = doc.to_string();
    match args.string("out") {
        Some(path) => std::fs::write(&path, text).map_err(|e| format!("{path}: {e}")),
        None => {
            println!("{text}");
            Ok(())
        }
    }
}
