//! `etqmpc`: plan, run and compare the docking controllers of the paper.
//!
//! Commands `plan`, `dock`, `sweep`, `study` and `reliability`; `etqmpc help`
//! prints their options ([`USAGE`]).

use controller::config::load_scenario_for_case;
use controller::docking::ControllerKind;
use controller::feedback::QuantFrame;
use controller::link::LinkSettings;
use controller::metrics::Metrics;
use controller::model::STATE_NAMES;
use controller::paper;
use controller::planner::DockingPlan;
use controller::reliability::LinkCase;
use controller::scenario::{parallel_map, Run, Scenario};
use controller::trigger::TriggerWeight;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `println!` that ignores a closed stdout (`etqmpc dock ... | head -1`), where
/// `println!` panics: the run goes on and writes its files.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// `print!` likewise.
macro_rules! put {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($arg)*);
    }};
}

const USAGE: &str = "usage:
  etqmpc plan  [--case 1|2] [--config FILE]
  etqmpc dock  [--case 1|2] [--controller etqmpc|mpc|bsc|all] [--config FILE]
               [--frame absolute|dock_relative|error] [--exact] --out DIR
  etqmpc sweep [--case 1|2] [--sigma S1,S2,...] [--config FILE] --out DIR
  etqmpc study [--case 1|2] [--config FILE] --out DIR
  etqmpc reliability [--case 1|2] [--seeds N] [--first-seed S] [--controllers etqmpc,mpc]
               [--loss P1,P2,...] [--latency L1,L2,...] [--burst MEAN:LENGTH|none]
               [--bandwidth B1,B2,...|none] [--config FILE] --out DIR
  etqmpc help | --help | COMMAND --help
    (defaults: case 1, or the file's `case`; dock: --controller all;
     sweep: --sigma 0.001,0.002,0.006,0.01,0.02; reliability: case 2, 100 seeds from 1,
     loss 0,0.1,0.3 x latency 0,0.2,0.5, burst 0.1:50, bandwidth 14000,5400)";

/// Parsed command line: the subcommand and its `--flag value` options.
struct Args {
    command: String,
    options: BTreeMap<String, String>,
    flags: Vec<String>,
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let command = it.next().ok_or("missing command")?;
    let mut options = BTreeMap::new();
    let mut flags = Vec::new();
    while let Some(a) = it.next() {
        let name = a
            .strip_prefix("--")
            .ok_or_else(|| format!("unexpected argument `{a}`"))?
            .to_string();
        if name == "exact" {
            flags.push(name);
            continue;
        }
        let value = it
            .next()
            .filter(|v| !v.starts_with("--"))
            .ok_or_else(|| format!("--{name} needs a value"))?;
        if options.insert(name.clone(), value).is_some() {
            return Err(format!("--{name} given twice"));
        }
    }
    Ok(Args {
        command,
        options,
        flags,
    })
}

impl Args {
    fn check_known(&self, known: &[&str]) -> Result<(), String> {
        for k in self.options.keys().chain(self.flags.iter()) {
            if !known.contains(&k.as_str()) {
                return Err(format!(
                    "unknown option --{k} for `{}` (allowed: {})",
                    self.command,
                    known
                        .iter()
                        .map(|k| format!("--{k}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            }
        }
        Ok(())
    }

    fn out_dir(&self) -> Result<PathBuf, String> {
        self.options
            .get("out")
            .map(PathBuf::from)
            .ok_or_else(|| "--out DIR is required".to_string())
    }

    /// The scenario: built-in case (1 unless `--case`), optionally overridden by a file.
    fn scenario(&self) -> Result<Scenario, String> {
        self.scenario_or(1)
    }

    /// As [`Self::scenario`], with `default_case` when neither `--case` nor the file says.
    fn scenario_or(&self, default_case: u8) -> Result<Scenario, String> {
        let case: u8 = match self.options.get("case") {
            None => default_case,
            Some(c) => c
                .parse()
                .ok()
                .filter(|c| (1..=2).contains(c))
                .ok_or_else(|| format!("--case must be 1 or 2, got `{c}`"))?,
        };
        let mut s = match self.options.get("config") {
            Some(path) => {
                let file = load_scenario_for_case(Path::new(path), case)?;
                if self.options.contains_key("case") && file.case != case {
                    return Err(format!(
                        "--case {case} contradicts `case = {}` in {path}",
                        file.case
                    ));
                }
                file
            }
            None => Scenario::case(case).map_err(|e| e.to_string())?,
        };
        if let Some(f) = self.options.get("frame") {
            s.controller.feedback.frame = parse_frame(f)?;
        }
        s.validate().map_err(|e| e.to_string())?;
        // For every command: all but `dock --controller mpc|bsc` and `reliability
        // --controllers mpc` run ETQMPC.
        for caveat in s.controller.caveats(ControllerKind::Etqmpc) {
            eprintln!("etqmpc: warning: {caveat}");
        }
        Ok(s)
    }
}

fn parse_frame(f: &str) -> Result<QuantFrame, String> {
    match f {
        "absolute" => Ok(QuantFrame::Absolute),
        "dock_relative" => Ok(QuantFrame::DockRelative),
        "error" => Ok(QuantFrame::Error),
        _ => Err(format!(
            "--frame must be absolute, dock_relative or error, got `{f}`"
        )),
    }
}

/// Create `--out` and make sure a file can be written there, before the run:
/// a bad path found after a Monte Carlo run would lose it.
fn prepare_out_dir(out: &Path) -> Result<(), String> {
    let cannot = |e: std::io::Error| format!("--out {}: cannot write there: {e}", out.display());
    std::fs::create_dir_all(out).map_err(cannot)?;
    let probe = out.join(".etqmpc-write-check");
    std::fs::write(&probe, b"").map_err(cannot)?;
    std::fs::remove_file(&probe).map_err(cannot)
}

fn main() -> ExitCode {
    // `etqmpc dock --help` asks for the usage, not for a value of `--help`.
    if std::env::args().skip(1).any(|a| a == "--help" || a == "-h") {
        say!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    let result = parse_args().and_then(|args| match args.command.as_str() {
        "plan" => cmd_plan(&args),
        "dock" => cmd_dock(&args),
        "sweep" => cmd_sweep(&args),
        "study" => cmd_study(&args),
        "reliability" => cmd_reliability(&args),
        "help" => {
            say!("{USAGE}");
            Ok(())
        }
        other => Err(format!("unknown command `{other}`")),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("etqmpc: {e}\n{USAGE}");
            ExitCode::from(2)
        }
    }
}

fn cmd_plan(args: &Args) -> Result<(), String> {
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

fn cmd_dock(args: &Args) -> Result<(), String> {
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

fn paper_json(case: u8) -> Value {
    let mut m = serde_json::Map::new();
    for c in ["etqmpc", "mpc", "bsc"] {
        let mse = paper::mse(case, c).map(|v| {
            STATE_NAMES
                .iter()
                .zip(v)
                .map(|(n, x)| (n.to_string(), json!(x)))
                .collect::<serde_json::Map<_, _>>()
        });
        m.insert(
            c.into(),
            json!({"mse": mse, "solves": paper::solves(case, c)}),
        );
    }
    Value::Object(m)
}

fn write_json(path: &Path, v: &Value) -> Result<(), String> {
    let text = serde_json::to_string_pretty(v).expect("serialisable");
    std::fs::write(path, text + "\n").map_err(|e| format!("{}: {e}", path.display()))
}

fn print_tables(case: u8, runs: &[Run]) {
    let table = if case == 1 { 1 } else { 2 };
    say!("\nTable {table} (Case {case}): MSE per channel, ours beside the paper's");
    put!("{:<14}", "controller");
    for n in STATE_NAMES {
        put!("{n:>11}");
    }
    say!();
    for r in runs {
        put!("{:<14}", r.label());
        for n in STATE_NAMES {
            put!("{:>11.3e}", r.metrics.mse[n]);
        }
        say!();
        if !r.exact {
            if let Some(p) = paper::mse(case, r.kind.as_str()) {
                put!("{:<14}", "  paper");
                for v in p {
                    put!("{v:>11.3e}");
                }
                say!();
            }
        }
    }
    say!("\nTable 3 (Case {case}): solves, final errors, thrust");
    say!(
        "{:<14}{:>8}{:>8}{:>12}{:>12}{:>10}{:>10}{:>9}{:>12}",
        "controller",
        "solves",
        "paper",
        "pos err m",
        "vel err m/s",
        "max|U| N",
        "failures",
        "local",
        "bits/s"
    );
    let mpc_solves = runs
        .iter()
        .find(|r| r.label() == "mpc")
        .map(|r| r.metrics.solves);
    for r in runs {
        let m: &Metrics = &r.metrics;
        let paper = if r.exact {
            None
        } else {
            paper::solves(case, r.kind.as_str())
        };
        say!(
            "{:<14}{:>8}{:>8}{:>12.2e}{:>12.2e}{:>10.1}{:>10}{:>9}{:>12.0}",
            r.label(),
            m.solves,
            paper.map_or("-".to_string(), |p| p.to_string()),
            m.final_position_error,
            m.final_velocity_error,
            m.max_abs_thrust,
            m.solver_failures,
            m.local_mode_ticks,
            m.bits_per_second
        );
    }
    if let (Some(mpc), Some(et)) = (
        mpc_solves,
        runs.iter()
            .find(|r| r.label() == "etqmpc")
            .map(|r| r.metrics.solves),
    ) {
        if et > 0 {
            let ours = (mpc as f64 / et as f64 - 1.0) * 100.0;
            let p =
                paper::solves(case, "etqmpc").map_or(0.0, |e| (2000.0 / e as f64 - 1.0) * 100.0);
            say!("computing improvement (solves_mpc / solves_etqmpc - 1): ours {ours:.1} %, paper {p:.1} %");
        }
    }
}

fn parse_sigmas(text: &str) -> Result<Vec<f64>, String> {
    text.split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x > 0.0)
                .ok_or_else(|| format!("--sigma entries must be numbers > 0, got `{v}`"))
        })
        .collect()
}

fn cmd_sweep(args: &Args) -> Result<(), String> {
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
fn cmd_study(args: &Args) -> Result<(), String> {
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

/// A comma-separated list of numbers, each in `[lo, hi]`, naming the flag.
fn parse_list(flag: &str, text: &str, lo: f64, hi: f64) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && (lo..=hi).contains(x))
                .ok_or_else(|| {
                    format!("--{flag} entries must be numbers in [{lo}, {hi}], got `{v}`")
                })
        })
        .collect::<Result<_, _>>()?;
    if v.len() > 100 {
        return Err(format!(
            "--{flag} takes at most 100 entries, got {}",
            v.len()
        ));
    }
    Ok(v)
}

/// An integer option in `[lo, hi]`, or `default` when absent.
fn int_option(args: &Args, flag: &str, default: u64, lo: u64, hi: u64) -> Result<u64, String> {
    match args.options.get(flag) {
        None => Ok(default),
        Some(v) => v
            .parse::<u64>()
            .ok()
            .filter(|n| (lo..=hi).contains(n))
            .ok_or_else(|| format!("--{flag} must be an integer in [{lo}, {hi}], got `{v}`")),
    }
}

fn parse_burst(text: &str) -> Result<Option<(f64, f64)>, String> {
    if text == "none" {
        return Ok(None);
    }
    let err = || {
        format!(
            "--burst must be MEAN:LENGTH with MEAN in (0, 1) (mean loss) and LENGTH in \
             [1, 100000] (mean burst, messages), or none; got `{text}`"
        )
    };
    let (m, l) = text.split_once(':').ok_or_else(err)?;
    let mean: f64 = m.trim().parse().map_err(|_| err())?;
    let length: f64 = l.trim().parse().map_err(|_| err())?;
    if !(mean > 0.0 && mean < 1.0 && (1.0..=1e5).contains(&length)) {
        return Err(err());
    }
    Ok(Some((mean, length)))
}

fn parse_controllers(text: &str) -> Result<Vec<ControllerKind>, String> {
    text.split(',')
        .map(|c| {
            ControllerKind::parse(c.trim()).ok_or_else(|| {
                format!("--controllers entries must be etqmpc, mpc or bsc, got `{c}`")
            })
        })
        .collect()
}

/// Monte Carlo over link settings and seeds (issue #7).
fn cmd_reliability(args: &Args) -> Result<(), String> {
    use controller::reliability::{
        default_cases, monte_carlo, DOCK_POSITION_TOL, DOCK_VELOCITY_TOL,
    };
    args.check_known(&[
        "case",
        "config",
        "seeds",
        "first-seed",
        "controllers",
        "loss",
        "latency",
        "burst",
        "bandwidth",
        "out",
    ])?;
    let mut base = args.scenario_or(2)?;
    let out = args.out_dir()?;
    let seeds = int_option(args, "seeds", 100, 1, 100_000)?;
    let seed0 = int_option(args, "first-seed", 1, 0, u64::MAX / 2)?;
    let kinds = parse_controllers(
        args.options
            .get("controllers")
            .map_or("etqmpc,mpc", String::as_str),
    )?;
    let losses = parse_list(
        "loss",
        args.options.get("loss").map_or("0,0.1,0.3", String::as_str),
        0.0,
        1.0,
    )?;
    let latencies = parse_list(
        "latency",
        args.options
            .get("latency")
            .map_or("0,0.2,0.5", String::as_str),
        0.0,
        10.0,
    )?;
    let burst = parse_burst(args.options.get("burst").map_or("0.1:50", String::as_str))?;
    let bandwidths = match args.options.get("bandwidth").map(String::as_str) {
        Some("none") => Vec::new(),
        b => parse_list("bandwidth", b.unwrap_or("14000,5400"), 1.0, 1e9)?,
    };
    // The file's link settings (header, keyframes, compensation) apply to every row.
    let template = base.link.clone();
    let mut cases = default_cases(&losses, &latencies, burst, &bandwidths);
    for c in &mut cases {
        let LinkCase { link, .. } = c;
        *link = LinkSettings {
            loss: link.loss,
            latency: link.latency,
            bandwidth: link.bandwidth,
            ..template.clone()
        };
        link.validate().map_err(|e| e.within("link").to_string())?;
    }
    base.link = template;
    let runs: u64 = cases
        .iter()
        .map(|c| if c.deterministic() { 1 } else { seeds })
        .sum::<u64>()
        * kinds.len() as u64;
    prepare_out_dir(&out)?;
    say!(
        "reliability: Case {}, {} link settings x {} controller(s), {} seed(s) each (1 for \
         a setting without randomness): {runs} runs ...",
        base.case,
        cases.len(),
        kinds.len(),
        seeds
    );
    let started = std::time::Instant::now();
    let cells = monte_carlo(&base, &cases, &kinds, seed0, seeds).map_err(|e| e.to_string())?;
    let wall = started.elapsed().as_secs_f64();
    write_json(
        &out.join("reliability.json"),
        &json!({
            "case": base.case,
            "seeds": seeds,
            "first_seed": seed0,
            "success": format!(
                "final position error < {DOCK_POSITION_TOL} m and velocity error < \
                 {DOCK_VELOCITY_TOL} m/s at t = {} s, thrust finite and within bounds",
                base.duration
            ),
            "wall_seconds": wall,
            "cases": cases,
            "cells": cells,
        }),
    )?;
    say!(
        "\n{:<44}{:>8}{:>6}{:>9}{:>11}{:>11}{:>11}{:>9}{:>9}{:>7}",
        "link",
        "ctrl",
        "runs",
        "docked",
        "pos med",
        "pos p95",
        "vel med",
        "bits/s",
        "solves",
        "s/run"
    );
    for c in &cells {
        say!(
            "{:<44}{:>8}{:>6}{:>8.0}%{:>9.1}mm{:>9.1}mm{:>7.1}cm/s{:>9.0}{:>9.0}{:>7.1}",
            c.case,
            c.controller,
            c.runs,
            c.success_rate * 100.0,
            c.position_error_median * 1e3,
            c.position_error_p95 * 1e3,
            c.velocity_error_median * 1e2,
            c.bits_per_second_mean,
            c.solves_mean,
            c.seconds_per_run
        );
    }
    say!(
        "wall {wall:.0} s; wrote {}",
        out.join("reliability.json").display()
    );
    Ok(())
}
