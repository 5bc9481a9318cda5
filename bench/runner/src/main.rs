//! `etqmpc-bench`: our side of `make bench` (issue #6). The Python harness in
//! `bench/harness.py` drives it; every output is one JSON document on stdout.
//!
//! ```text
//! etqmpc-bench problem --n N --count M [--t0 S] [--out FILE]
//!     The replay problem for horizon N: the Case I reference from t0, the M initial
//!     states of a closed loop of our SQP at tight tolerance (kkt 1e-10) on the nominal
//!     model from a small offset, and that tight solution of every solve (the
//!     accuracy reference), plus the OCP data the peers need (model, weights, bounds).
//! etqmpc-bench serve PROBLEM.json... [--qp-solver NAME] [--adjoint-iterations B]
//!     JSON lines on stdin: {"n":5,"mode":"sqp"|"rti","start":i,"count":c}; answers one
//!     line per request with the wall time (Rust Instant around Nmpc::solve), the
//!     iterations and the plan of each of the solves start..start+c of the replay
//!     (start = 0 starts a fresh, cold solver; otherwise it warm-starts from its own
//!     previous plan shifted by one tick).
//! etqmpc-bench closed-loop [--reps R] [--qp-solver NAME] [--horizon N] [--qp-active-set B]
//!     [--qp-first-active-set B] [--adjoint-iterations B] [--rti B]
//!     Case I, 20 s: controller CPU seconds per simulated second (thread CPU time around
//!     each controller tick) for ETQMPC and periodic MPC, quantized and exact feedback,
//!     the wall time of each solve (median, p99, max), the whole-run time, and the
//!     reference the peers' closed loop follows; `--horizon` replaces Case I's N,
//!     `--qp-active-set` its `nmpc.qp_active_set`; `--qp-first-active-set true|false`
//!     tries the Newton on the first QP at every horizon or at none (its
//!     `nmpc.qp_first_active_set_min_horizon` 1 or 201; default: from N = 8);
//!     `--adjoint-iterations true|false` (here and in `serve`) takes adjoint
//!     iterations at every horizon or at none (`nmpc.adjoint_iterations_min_horizon`
//!     1 or 201; default: from N = 10); `--rti true|false` sets `nmpc.rti`, one QP
//!     per solve.
//! etqmpc-bench cost [--n N]
//!     stdin: {"plans":[{"x0":[8],"refs":[[8]; N+1],"u":[6N]}, ...]};
//!     each plan rolled out on the nominal model and priced by our `Nmpc::cost` (default
//!     settings at horizon N): {"costs":[...],"xs":[...]}. What `make bench-test` checks
//!     the harness's shared evaluator against, on plans that violate the velocity box.
//! ```

mod cost;
mod cpu;
mod problem;
mod serve;

use std::collections::BTreeMap;
use std::process::ExitCode;

/// `--flag value` options after the subcommand; positional arguments apart.
pub struct Args {
    pub positional: Vec<String>,
    pub options: BTreeMap<String, String>,
}

impl Args {
    fn parse() -> Result<(String, Args), String> {
        let mut it = std::env::args().skip(1);
        let command = it
            .next()
            .ok_or("missing command (problem, serve, closed-loop, cost)")?;
        let mut positional = Vec::new();
        let mut options = BTreeMap::new();
        while let Some(a) = it.next() {
            match a.strip_prefix("--") {
                Some(name) => {
                    let v = it.next().ok_or_else(|| format!("--{name} needs a value"))?;
                    options.insert(name.to_string(), v);
                }
                None => positional.push(a),
            }
        }
        Ok((
            command,
            Args {
                positional,
                options,
            },
        ))
    }

    pub fn get<T: std::str::FromStr>(&self, name: &str, default: T) -> Result<T, String> {
        Ok(self.opt(name)?.unwrap_or(default))
    }

    /// `--name value` parsed, or `None` where it is not given.
    pub fn opt<T: std::str::FromStr>(&self, name: &str) -> Result<Option<T>, String> {
        self.options
            .get(name)
            .map(|v| {
                v.parse()
                    .map_err(|_| format!("--{name}: cannot parse `{v}`"))
            })
            .transpose()
    }

    pub fn string(&self, name: &str) -> Option<String> {
        self.options.get(name).cloned()
    }
}

/// NMPC settings: the defaults with `overrides` applied by field name, so a field
/// that a newer `NmpcSettings` adds (e.g. `qp_solver`) can be set without this
/// binary naming it, and an unknown one fails with serde's message.
pub fn nmpc_settings(
    overrides: &[(&str, serde_json::Value)],
) -> Result<controller::nmpc::NmpcSettings, String> {
    with_overrides(&controller::nmpc::NmpcSettings::default(), overrides)
}

/// The override that switches a `*_min_horizon` feature of the NMPC on at every
/// horizon (`on`) or at none.
pub fn everywhere(field: &'static str, on: bool) -> (&'static str, serde_json::Value) {
    let from = controller::nmpc::min_horizon_everywhere(on);
    (field, serde_json::json!(from))
}

/// `base` with `overrides` applied by field name (see [`nmpc_settings`]).
pub fn with_overrides(
    base: &controller::nmpc::NmpcSettings,
    overrides: &[(&str, serde_json::Value)],
) -> Result<controller::nmpc::NmpcSettings, String> {
    let mut v = serde_json::to_value(base).map_err(|e| e.to_string())?;
    for (k, val) in overrides {
        v[*k] = val.clone();
    }
    serde_json::from_value(v).map_err(|e| format!("NMPC settings: {e}"))
}

fn main() -> ExitCode {
    let result = Args::parse().and_then(|(cmd, args)| match cmd.as_str() {
        "problem" => problem::cmd_problem(&args),
        "serve" => serve::cmd_serve(&args),
        "closed-loop" => serve::cmd_closed_loop(&args),
        "cost" => cost::cmd_cost(&args),
        other => Err(format!("unknown command `{other}`")),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("etqmpc-bench: {e}");
            ExitCode::FAILURE
        }
    }
}
