//! What a run writes: the tables beside the paper's and the JSON files.

use controller::metrics::Metrics;
use controller::model::STATE_NAMES;
use controller::paper;
use controller::scenario::Run;
use serde_json::{json, Value};
use std::path::Path;

pub(crate) fn paper_json(case: u8) -> Value {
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

pub(crate) fn write_json(path: &Path, v: &Value) -> Result<(), String> {
    let text = serde_json::to_string_pretty(v).expect("serialisable");
    std::fs::write(path, text + "\n").map_err(|e| format!("{}: {e}", path.display()))
}

pub(crate) fn print_tables(case: u8, runs: &[Run]) {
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
