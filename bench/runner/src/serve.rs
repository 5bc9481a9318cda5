//! The solve server (interleaved blocks of the replay) and the closed-loop CPU run.

use crate::cpu::thread_cpu_s;
use crate::{everywhere, nmpc_settings, with_overrides, Args};
use controller::docking::{ControllerKind, DockingController};
use controller::metrics::Spread;
use controller::model::State;
use controller::nmpc::{Nmpc, NmpcSettings};
use controller::scenario::Scenario;
use controller::thrusters::Thrust;
use controller::Uuv;
use serde::Deserialize;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::io::{BufRead, Write};
use std::time::Instant;

/// The replay data `serve` needs from a problem file.
#[derive(Deserialize)]
struct Replay {
    n: usize,
    refs: Vec<[f64; 8]>,
    solves: Vec<ReplaySolve>,
}

#[derive(Deserialize)]
struct ReplaySolve {
    x0: [f64; 8],
}

#[derive(Deserialize)]
struct Request {
    n: usize,
    mode: String,
    start: usize,
    count: usize,
}

/// The options of `serve` that override settings of every mode.
struct ServeOptions {
    qp_solver: Option<String>,
    adjoint_iterations: Option<bool>,
}

/// Settings overrides of a mode; the options pass through when given.
fn mode_settings(n: usize, mode: &str, opts: &ServeOptions) -> Result<NmpcSettings, String> {
    let mut o = vec![("horizon", json!(n))];
    match mode {
        "sqp" => {}
        "rti" => o.push(("rti", json!(true))),
        other => return Err(format!("mode must be sqp or rti, got `{other}`")),
    }
    if let Some(q) = &opts.qp_solver {
        o.push(("qp_solver", json!(q)));
    }
    if let Some(on) = opts.adjoint_iterations {
        o.push(everywhere("adjoint_iterations_min_horizon", on));
    }
    nmpc_settings(&o)
}

pub fn cmd_serve(args: &Args) -> Result<(), String> {
    let opts = ServeOptions {
        qp_solver: args.string("qp-solver"),
        adjoint_iterations: args.opt::<bool>("adjoint-iterations")?,
    };
    let mut replays = HashMap::new();
    for path in &args.positional {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
        let r: Replay = serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
        replays.insert(r.n, r);
    }
    let settings_shown =
        serde_json::to_value(mode_settings(5, "sqp", &opts)?).map_err(|e| e.to_string())?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    writeln!(
        out,
        "{}",
        json!({"ready": true, "settings": settings_shown})
    )
    .map_err(|e| e.to_string())?;
    out.flush().map_err(|e| e.to_string())?;
    let mut solvers: HashMap<(usize, String), (Nmpc, usize, Thrust)> = HashMap::new();
    for line in std::io::stdin().lock().lines() {
        let line = line.map_err(|e| e.to_string())?;
        if line.trim().is_empty() {
            continue;
        }
        let answer = match serve_one(&line, &replays, &mut solvers, &opts) {
            Ok(v) => v,
            Err(e) => json!({ "error": e }),
        };
        writeln!(out, "{answer}").map_err(|e| e.to_string())?;
        out.flush().map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn serve_one(
    line: &str,
    replays: &HashMap<usize, Replay>,
    solvers: &mut HashMap<(usize, String), (Nmpc, usize, Thrust)>,
    opts: &ServeOptions,
) -> Result<Value, String> {
    let req: Request = serde_json::from_str(line).map_err(|e| format!("request: {e}"))?;
    let replay = replays
        .get(&req.n)
        .ok_or_else(|| format!("no problem loaded for N = {}", req.n))?;
    let key = (req.n, req.mode.clone());
    if req.start == 0 || !solvers.contains_key(&key) {
        let nmpc = Nmpc::new(mode_settings(req.n, &req.mode, opts)?, Uuv::default())
            .map_err(|e| e.to_string())?;
        solvers.insert(key.clone(), (nmpc, 0, Thrust::zeros()));
    }
    let (nmpc, next, u_prev) = solvers.get_mut(&key).expect("inserted above");
    if *next != req.start {
        return Err(format!(
            "blocks must be consecutive: expected start {next}, got {}",
            req.start
        ));
    }
    let n = req.n;
    let (mut times, mut iters, mut qp_iters, mut conv, mut plans) =
        (vec![], vec![], vec![], vec![], vec![]);
    for i in req.start..(req.start + req.count).min(replay.solves.len()) {
        for (j, r) in nmpc.references_mut().iter_mut().enumerate() {
            *r = State::from(replay.refs[i + j]);
        }
        let x0 = State::from(replay.solves[i].x0);
        let shift = usize::from(i > 0);
        let started = Instant::now();
        let result = nmpc.solve(&x0, u_prev, shift);
        let us = started.elapsed().as_secs_f64() * 1e6;
        let info = result.map_err(|e| format!("solve {i} at N = {n}: {e}"))?;
        times.push(us);
        iters.push(info.iterations);
        qp_iters.push(info.qp_iterations);
        conv.push(info.converged);
        let plan = nmpc.planned_thrust();
        plans.push(
            plan.iter()
                .flat_map(|u| u.iter().copied())
                .collect::<Vec<f64>>(),
        );
        // The replay's applied thrust is the reference solver's; ours is what this
        // solver would apply, and it feeds only the (off) rate weight.
        *u_prev = plan[0];
        *next = i + 1;
    }
    Ok(json!({
        "times_us": times, "iterations": iters, "qp_iterations": qp_iters,
        "converged": conv, "u": plans,
    }))
}

/// One Case I run tick by tick, timing the controller alone; also returns the
/// state the controller saw at every tick (quantized unless `exact`), recorded
/// outside the timed calls.
fn timed_run(
    scenario: &Scenario,
    kind: ControllerKind,
    exact: bool,
) -> Result<(Value, Vec<State>), String> {
    let mut settings = scenario.controller.clone();
    if exact {
        settings.feedback.quantize = false;
    }
    let x0 = State::from(scenario.uuv0);
    let wall0 = Instant::now();
    let cpu0 = thread_cpu_s();
    let mut ctrl =
        DockingController::new(kind, &settings, &x0, &scenario.dock).map_err(|e| e.to_string())?;
    let setup_cpu = thread_cpu_s() - cpu0;
    let plant = settings.uuv().map_err(|e| e.to_string())?;
    let dt = scenario.dt();
    let steps = scenario.steps();
    let (mut ctrl_cpu, mut ctrl_wall) = (0.0, 0.0);
    let mut x = x0;
    let mut sq = 0.0;
    let mut seen = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * dt;
        let dock = scenario.dock_state(t);
        let c0 = thread_cpu_s();
        let w0 = Instant::now();
        let out = ctrl.step(t, &x, &dock);
        ctrl_wall += w0.elapsed().as_secs_f64();
        ctrl_cpu += thread_cpu_s() - c0;
        seen.push(out.x_q);
        let e = controller::frames::state_difference(&out.x_d, &x);
        sq += e.fixed_rows::<3>(0).norm_squared() / 3.0;
        x = plant.rk4(&x, &out.thrust, &scenario.disturbance(&x), dt);
    }
    let loop_wall = wall0.elapsed().as_secs_f64();
    let sim_s = steps as f64 * dt;
    let stats = ctrl.stats();
    let solve_s = stats.solve_time_total_us * 1e-6;
    let per_solve = &stats.solve_time_us;
    // The nearest rank, as the replay's `np.percentile(..., method="nearest")`
    // in bench/harness.py. (This used to round the rank down: of the 26 solves
    // of ETQMPC on exact feedback at N = 100 it reported the second longest as
    // the p99, which hid a 1-in-26 slow solve.)
    let spread = Spread::of(per_solve);
    let row = json!({
        "controller_cpu_s_per_sim_s": ctrl_cpu / sim_s,
        "controller_wall_s_per_sim_s": ctrl_wall / sim_s,
        "solve_wall_s_per_sim_s": solve_s / sim_s,
        "non_solve_wall_s_per_sim_s": (ctrl_wall - solve_s) / sim_s,
        "setup_cpu_s": setup_cpu,
        "loop_wall_s": loop_wall,
        "solves": stats.solves,
        "local_ticks": stats.local_ticks,
        "terminal_slack_active": stats.terminal_slack_active,
        "solver_failures": stats.solver_failures,
        "mse_position_mean": sq / steps as f64,
        // Wall time of each solve: what has to fit the 10 ms period.
        "solve_us": {
            "median": spread.median,
            "p99": spread.p99,
            "max": spread.max,
            "over_2ms": per_solve.iter().filter(|us| **us > 2000.0).count(),
        },
    });
    Ok((row, seen))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn cmd_closed_loop(args: &Args) -> Result<(), String> {
    let reps: usize = args.get("reps", 3)?;
    let mut overrides = Vec::new();
    if let Some(q) = args.string("qp-solver") {
        overrides.push(("qp_solver", json!(q)));
    }
    if let Some(on) = args.opt::<bool>("qp-active-set")? {
        overrides.push(("qp_active_set", json!(on)));
    }
    if let Some(on) = args.opt::<bool>("adjoint-iterations")? {
        overrides.push(everywhere("adjoint_iterations_min_horizon", on));
    }
    if let Some(on) = args.opt::<bool>("qp-first-active-set")? {
        overrides.push(everywhere("qp_first_active_set_min_horizon", on));
    }
    if let Some(on) = args.opt::<bool>("rti")? {
        overrides.push(("rti", json!(on)));
    }
    if let Some(n) = args.opt::<usize>("horizon")? {
        overrides.push(("horizon", json!(n)));
    }
    let mut scenario = Scenario::case(1).map_err(|e| e.to_string())?;
    // On Case I's own settings (not the defaults): only the named fields change.
    scenario.controller.nmpc = with_overrides(&scenario.controller.nmpc, &overrides)?;
    scenario
        .controller
        .nmpc
        .validate()
        .map_err(|e| e.to_string())?;
    let mut rows = serde_json::Map::new();
    let mut quantized_states = Vec::new();
    for (kind, exact) in [
        (ControllerKind::Etqmpc, false),
        (ControllerKind::Mpc, false),
        (ControllerKind::Etqmpc, true),
        (ControllerKind::Mpc, true),
    ] {
        let label = format!("{}{}", kind.as_str(), if exact { "_exact" } else { "" });
        let mut runs = Vec::new();
        let mut whole = Vec::new();
        for _ in 0..reps {
            let (row, seen) = timed_run(&scenario, kind, exact)?;
            runs.push(row);
            if kind == ControllerKind::Etqmpc && !exact {
                quantized_states = seen;
            }
            // The whole run as a user starts it: planning, controller, plant, metrics.
            let w0 = Instant::now();
            scenario.run(kind, exact).map_err(|e| e.to_string())?;
            whole.push(w0.elapsed().as_secs_f64());
        }
        let pick = |key: &str| {
            median(
                runs.iter()
                    .map(|r| r[key].as_f64().unwrap_or(f64::NAN))
                    .collect(),
            )
        };
        let mut row = runs[0].clone();
        for key in [
            "controller_cpu_s_per_sim_s",
            "controller_wall_s_per_sim_s",
            "solve_wall_s_per_sim_s",
            "non_solve_wall_s_per_sim_s",
            "setup_cpu_s",
        ] {
            row[key] = json!(pick(key));
        }
        let whole_s = median(whole);
        row["whole_run_wall_s"] = json!(whole_s);
        row["realtime_factor"] = json!(scenario.duration / whole_s);
        row["reps"] = json!(reps);
        rows.insert(label, row);
    }
    // The reference the peers' closed loop follows: Case I from t = 0, one sample
    // per tick plus a horizon's worth beyond the end.
    let plan = crate::problem::case1_plan()?;
    let dt = scenario.dt();
    let n_ref = scenario.steps() + 201;
    let refs: Vec<Vec<f64>> = (0..n_ref)
        .map(|j| plan.reference(j as f64 * dt).iter().copied().collect())
        .collect();
    let doc = json!({
        "runs": rows,
        "duration": scenario.duration,
        "horizon": scenario.controller.nmpc.horizon,
        "nmpc_settings": serde_json::to_value(&scenario.controller.nmpc).map_err(|e| e.to_string())?,
        "uuv0": scenario.uuv0,
        "refs": refs,
        // What ETQMPC saw at each tick on quantized feedback: the peers' RTI is
        // replayed on it (their closed loop runs on exact feedback).
        "quantized_states": quantized_states
            .iter()
            .map(|x| x.iter().copied().collect::<Vec<f64>>())
            .collect::<Vec<_>>(),
        "ocp": crate::problem::ocp_data(&Uuv::default(), &scenario.controller.nmpc),
    });
    println!("{doc}");
    Ok(())
}
