//! The command line: options, their values and ranges, the output folder.

use controller::config::load_scenario_for_case;
use controller::docking::ControllerKind;
use controller::feedback::QuantFrame;
use controller::scenario::Scenario;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Parsed command line: the subcommand and its `--flag value` options.
pub(crate) struct Args {
    pub(crate) command: String,
    pub(crate) options: BTreeMap<String, String>,
    pub(crate) flags: Vec<String>,
}

pub(crate) fn parse_args() -> Result<Args, String> {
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
    pub(crate) fn check_known(&self, known: &[&str]) -> Result<(), String> {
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

    pub(crate) fn out_dir(&self) -> Result<PathBuf, String> {
        self.options
            .get("out")
            .map(PathBuf::from)
            .ok_or_else(|| "--out DIR is required".to_string())
    }

    /// The scenario: built-in case (1 unless `--case`), optionally overridden by a file.
    pub(crate) fn scenario(&self) -> Result<Scenario, String> {
        self.scenario_or(1)
    }

    /// As [`Self::scenario`], with `default_case` when neither `--case` nor the file says.
    pub(crate) fn scenario_or(&self, default_case: u8) -> Result<Scenario, String> {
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
pub(crate) fn prepare_out_dir(out: &Path) -> Result<(), String> {
    let cannot = |e: std::io::Error| format!("--out {}: cannot write there: {e}", out.display());
    std::fs::create_dir_all(out).map_err(cannot)?;
    let probe = out.join(".etqmpc-write-check");
    std::fs::write(&probe, b"").map_err(cannot)?;
    std::fs::remove_file(&probe).map_err(cannot)
}

pub(crate) fn parse_sigmas(text: &str) -> Result<Vec<f64>, String> {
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

/// A comma-separated list of numbers, each in `[lo, hi]`, naming the flag.
pub(crate) fn parse_list(flag: &str, text: &str, lo: f64, hi: f64) -> Result<Vec<f64>, String> {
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
pub(crate) fn int_option(
    args: &Args,
    flag: &str,
    default: u64,
    lo: u64,
    hi: u64,
) -> Result<u64, String> {
    match args.options.get(flag) {
        None => Ok(default),
        Some(v) => v
            .parse::<u64>()
            .ok()
            .filter(|n| (lo..=hi).contains(n))
            .ok_or_else(|| format!("--{flag} must be an integer in [{lo}, {hi}], got `{v}`")),
    }
}

pub(crate) fn parse_burst(text: &str) -> Result<Option<(f64, f64)>, String> {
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

pub(crate) fn parse_controllers(text: &str) -> Result<Vec<ControllerKind>, String> {
    text.split(',')
        .map(|c| {
            ControllerKind::parse(c.trim()).ok_or_else(|| {
                format!("--controllers entries must be etqmpc, mpc or bsc, got `{c}`")
            })
        })
        .collect()
}
