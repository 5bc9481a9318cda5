//! `etqmpc`: plan, run and compare the docking controllers of the paper.
//!
//! Commands `plan`, `dock`, `sweep`, `study` and `reliability`; `etqmpc help`
//! prints their options ([`USAGE`]).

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

mod args;
mod commands;
mod output;
mod reliability;

use args::parse_args;
use commands::{cmd_dock, cmd_plan, cmd_study, cmd_sweep};
use reliability::cmd_reliability;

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

/// Why a run stopped: a command line that is not one (the usage follows the
/// message), or a command that refused its options or input or failed in its
/// run (the message, which names the option or field, and a pointer to the usage:
/// fifteen lines of it under "invalid `controller.nmpc.horizon`" hid the message).
enum Stop {
    Usage(String),
    Failed(String),
}

fn main() -> ExitCode {
    // `etqmpc dock --help` asks for the usage, not for a value of `--help`.
    if std::env::args().skip(1).any(|a| a == "--help" || a == "-h") {
        say!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    let result = parse_args().map_err(Stop::Usage).and_then(|args| {
        let command = match args.command.as_str() {
            "plan" => cmd_plan,
            "dock" => cmd_dock,
            "sweep" => cmd_sweep,
            "study" => cmd_study,
            "reliability" => cmd_reliability,
            "help" => {
                say!("{USAGE}");
                return Ok(());
            }
            other => return Err(Stop::Usage(format!("unknown command `{other}`"))),
        };
        command(&args).map_err(Stop::Failed)
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Stop::Usage(e)) => {
            eprintln!("etqmpc: {e}\n{USAGE}");
            ExitCode::from(2)
        }
        Err(Stop::Failed(e)) => {
            eprintln!("etqmpc: {e}\n(`etqmpc help` lists the commands and their options)");
            ExitCode::from(2)
        }
    }
}
