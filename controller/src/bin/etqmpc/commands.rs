//! `plan`, `dock`, `sweep` and `study`.

use controller::docking::ControllerKind;
use controller::feedback::QuantFrame;
use controller::planner::DockingPlan;
use controller::scenario::{parallel_map, Run, Scenario};
use controller::trigger::TriggerWeight;
use serde_json::{json, Value};

use crate::args::{parse_sigmas, prepare_out_dir, Args};
use crate::output::{paper_json, print_tables, write_json};

pub(crate) fn cmd_plan(args: &Args) -> Result<(), String> {
    args.check_known(&["case", "config"])?;
    let s = args.scenario()?;
    let x0 = controller::State::from(s.uuv0);
    let plan = DockingPlan::plan(&s.controller.planner, &x0, &s.dock).map_err(|e| e.to_string())?;
    let sum = plan.summary();
    say!("Case {} docking reference (SPEC §4, §9)", s.case);
    say!(
        "  straight-line distance  {:8.3} m",
        sum.straight_line_distance
    );
    say!("  path length             {:8.3} m", sum.path_length);
    say!(
        "  peak reference speed    {:8.3} m/s at t = {:.2} s",
        sum.peak_speed,
        sum.peak_speed_time
    );
    say!("  docking time Td         {:8.3} s", sum.duration);
    say!("  snap cost               {:8.3e}", plan.snap_cost());
    Ok(())
}

/// Run (kind, exact) jobs of one scenario in parallel.
fn run_all(s: &Scenario, jobs: &[(ControllerKind, bool)]) -> Result<Vec<Run>, String> {
    parallel_map(jobs, |&(kind, exact)| {
        s.run(kind, exact).map_err(|e| e.to_string())
    })
    .into_iter()
    .collect()
}

pub(crate) fn cmd_dock(args: &Args) -> Result<(), String> {
    args.check_known(&["case", "config", "controller", "out", "frame", "exact"])?;
    let s = args.scenario()?;
    let out = args.out_dir()?;
    let exact = args.flags.iter().any(|f| f == "exact");
    let which = args.options.get("controller").map_or("all", String::as_str);
    let jobs: Vec<(ControllerKind, bool)> = if which == "all" {
        let mut j: Vec<_> = ControllerKind::ALL.iter().map(|&k| (k, exact)).collect();
        if !exact {
            j.extend(ControllerKind::ALL.iter().map(|&k| (k, true)));
        }
        j
    } else {
        let k = ControllerKind::parse(which).ok_or_else(|| {
            format!("--controller must be etqmpc, mpc, bsc or all, got `{which}`")
        })?;
        vec![(k, exact)]
    };
    prepare_out_dir(&out)?;
    say!(
        "Case {}: running {} controller run(s) of {} steps ...",
        s.case,
        jobs.len(),
        s.steps()
    );
    let runs = run_all(&s, &jobs)?;
    let mut controllers = serde_json::Map::new();
    for r in &runs {
        let path = out.join(format!("{}.csv", r.label()));
        std::fs::write(&path, r.csv()).map_err(|e| format!("{}: {e}", path.display()))?;
        controllers.insert(
            r.label(),
            serde_json::to_value(&r.metrics).expect("serialisable"),
        );
    }
    let summary = json!({
        "case": s.case,
        "steps": s.steps(),
        "dt": s.dt(),
        "controllers": controllers,
        "paper": paper_json(s.case),
    });
    write_json(&out.join("summary.json"), &summary)?;
    print_tables(s.case, &runs);
    say!("wrote {}", out.display());
    Ok(())
}

pub(crate) fn cmd_sweep(args: &Args) -> Result<(), String> {
    args.check_known(&["case", "config", "sigma", "out"])?;
    let base = args.scenario()?;
    let out = args.out_dir()?;
    let sigmas = parse_sigmas(
        args.options
            .get("sigma")
            .map_or("0.001,0.002,0.006,0.01,0.02", String::as_str),
    )?;
    let scenarios: Vec<Scenario> = sigmas
        .iter()
        .map(|&sigma| {
            let mut s = base.clone();
            s.controller.trigger.sigma = sigma;
            s
        })
        .collect();
    prepare_out_dir(&out)?;
    say!("sweeping sigma over {sigmas:?} (Case {}) ...", base.case);
    let runs = run_scenarios(&scenarios, ControllerKind::Etqmpc)?;
    let rows: Vec<Value> = sigmas
        .iter()
        .zip(&runs)
        .map(|(sigma, r)| {
            json!({"sigma": sigma, "solves": r.metrics.solves,
                   "mse_position_mean": r.metrics.mse_position_mean,
                   "mse_velocity_mean": r.metrics.mse_velocity_mean,
                   "mse": r.metrics.mse, "final_position_error": r.metrics.final_position_error})
        })
        .collect();
    write_json(
        &out.join("sweep.json"),
        &json!({"case": base.case, "rows": rows}),
    )?;
    say!(
        "{:>9}{:>8}{:>14}{:>14}",
        "sigma",
        "solves",
        "pos MSE",
        "vel MSE"
    );
    for (sigma, r) in sigmas.iter().zip(&runs) {
        say!(
            "{sigma:>9}{:>8}{:>14.3e}{:>14.3e}",
            r.metrics.solves,
            r.metrics.mse_position_mean,
            r.metrics.mse_velocity_mean
        );
    }
    say!("wrote {}", out.join("sweep.json").display());
    Ok(())
}

/// Run one controller on several scenarios in parallel.
fn run_scenarios(scenarios: &[Scenario], kind: ControllerKind) -> Result<Vec<Run>, String> {
    parallel_map(scenarios, |s| s.run(kind, false).map_err(|e| e.to_string()))
        .into_iter()
        .collect()
}

/// The design choices SPEC §6, §7, §9 ask to report: quantizer frame, input-rate
/// weight and trigger weight, for ETQMPC and periodic MPC.
pub(crate) fn cmd_study(args: &Args) -> Result<(), String> {
    args.check_known(&["case", "config", "out"])?;
    let base = args.scenario()?;
    let out = args.out_dir()?;
    let mut variants: Vec<(String, Scenario)> = Vec::new();
    for frame in [
        QuantFrame::Absolute,
        QuantFrame::DockRelative,
        QuantFrame::Error,
    ] {
        let mut s = base.clone();
        s.controller.feedback.frame = frame;
        variants.push((format!("frame={}", frame.as_str()), s));
    }
    let mut s = base.clone();
    s.controller.nmpc.s = [1e-3; 6];
    // The Riccati QP solver has no input-rate term: this variant runs on Clarabel.
    s.controller.nmpc.qp_solver = controller::nmpc::QpSolverKind::Clarabel;
    variants.push(("rate_weight S=1e-3".into(), s));
    let mut s = base.clone();
    s.controller.trigger.weight = TriggerWeight::Terminal;
    variants.push(("trigger_weight W=P".into(), s));
    prepare_out_dir(&out)?;
    say!(
        "study: {} variants x (etqmpc, mpc), Case {} ...",
        variants.len(),
        base.case
    );
    let scenarios: Vec<Scenario> = variants.iter().map(|v| v.1.clone()).collect();
    let et = run_scenarios(&scenarios, ControllerKind::Etqmpc)?;
    let mpc = run_scenarios(&scenarios, ControllerKind::Mpc)?;
    say!(
        "{:<22}{:>10}{:>8}{:>12}{:>12}{:>12}{:>12}{:>10}",
        "variant",
        "ctrl",
        "solves",
        "pos MSE",
        "vel MSE",
        "pos err m",
        "TV(U) N",
        "bits/s"
    );
    let mut rows = Vec::new();
    for ((name, _), (e, m)) in variants.iter().zip(et.iter().zip(&mpc)) {
        for r in [e, m] {
            let x = &r.metrics;
            say!(
                "{:<22}{:>10}{:>8}{:>12.3e}{:>12.3e}{:>12.2e}{:>12.3e}{:>10.0}",
                name,
                r.kind.as_str(),
                x.solves,
                x.mse_position_mean,
                x.mse_velocity_mean,
                x.final_position_error,
                x.thrust_total_variation,
                x.bits_per_second
            );
            rows.push(json!({"variant": name, "controller": r.kind.as_str(), "metrics": x}));
        }
    }
    write_json(
        &out.join("study.json"),
        &json!({"case": base.case, "rows": rows}),
    )?;
    say!("wrote {}", out.join("study.json").display());
    Ok(())
}
