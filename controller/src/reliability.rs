//! Monte Carlo over link settings and seeds (issue #7): docking success rate,
//! final errors and the bits per second each controller needs.
//!
//! Success (the issue-3 docking criterion): at the end of the run (t = 20 s for the
//! paper's cases) the position error is below 3 cm and the velocity error below
//! 10 cm/s, with every thrust finite and within its bound.

use crate::docking::ControllerKind;
use crate::error::Error;
use crate::link::{LinkSettings, LossModel};
use crate::metrics::Metrics;
use crate::scenario::{parallel_map, Scenario};
use serde::Serialize;
use std::time::Instant;

/// Final position error below which a run docked, m.
pub const DOCK_POSITION_TOL: f64 = 0.03;
/// Final velocity error below which a run docked, m/s.
pub const DOCK_VELOCITY_TOL: f64 = 0.10;

/// Whether a run docked (see the module documentation).
pub fn docked(m: &Metrics, u_max: f64) -> bool {
    m.final_position_error < DOCK_POSITION_TOL
        && m.final_velocity_error < DOCK_VELOCITY_TOL
        && m.max_abs_thrust.is_finite()
        && m.max_abs_thrust <= u_max
}

/// One link setting of the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkCase {
    pub name: String,
    /// The link (its seed is replaced by each run's).
    pub link: LinkSettings,
}

impl LinkCase {
    /// Without randomness one run stands for every seed.
    pub fn deterministic(&self) -> bool {
        self.link.loss.mean_loss() == 0.0
    }
}

/// The default table: independent loss x latency, a bursty row, bandwidth rows.
pub fn default_cases(
    losses: &[f64],
    latencies: &[f64],
    burst: Option<(f64, f64)>,
    bandwidths: &[f64],
) -> Vec<LinkCase> {
    let mut cases = Vec::new();
    for &latency in latencies {
        for &p in losses {
            let loss = if p == 0.0 {
                LossModel::None
            } else {
                LossModel::Independent { p }
            };
            cases.push(LinkCase {
                name: format!("loss {:.0} % latency {latency} s", p * 100.0),
                link: LinkSettings {
                    loss,
                    latency,
                    ..Default::default()
                },
            });
        }
    }
    if let Some((mean, length)) = burst {
        cases.push(LinkCase {
            name: format!(
                "bursty {:.0} % (mean burst {length} msgs) latency 0 s",
                mean * 100.0
            ),
            link: LinkSettings {
                loss: LossModel::bursty(mean, length),
                ..Default::default()
            },
        });
    }
    for &b in bandwidths {
        cases.push(LinkCase {
            name: format!("bandwidth {b} bit/s"),
            link: LinkSettings {
                bandwidth: b,
                ..Default::default()
            },
        });
    }
    cases
}

/// One run's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    pub seed: u64,
    pub docked: bool,
    pub final_position_error: f64,
    pub final_velocity_error: f64,
    pub bits_per_second: f64,
    pub solves: u64,
    pub solver_failures: u64,
    pub lost_samples: u64,
    pub max_abs_thrust: f64,
    /// Wall time of the run on one thread, s.
    pub seconds: f64,
}

/// The summary of one (link case, controller) cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    pub case: String,
    pub controller: &'static str,
    pub deterministic: bool,
    /// Runs made (1 for a deterministic case).
    pub runs: usize,
    pub success_rate: f64,
    pub position_error_median: f64,
    pub position_error_p95: f64,
    pub velocity_error_median: f64,
    pub velocity_error_p95: f64,
    pub bits_per_second_mean: f64,
    pub solves_mean: f64,
    pub lost_fraction_mean: f64,
    pub max_abs_thrust: f64,
    pub seconds_per_run: f64,
    pub outcomes: Vec<Outcome>,
}

/// Nearest-rank percentile `q` in (0, 1] of `v` (empty: NaN).
pub fn percentile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let rank = (q * s.len() as f64).ceil() as usize;
    s[rank.clamp(1, s.len()) - 1]
}

/// Run every (case, controller, seed) on all cores; seeds `seed0 .. seed0 + seeds`.
pub fn monte_carlo(
    base: &Scenario,
    cases: &[LinkCase],
    kinds: &[ControllerKind],
    seed0: u64,
    seeds: u64,
) -> Result<Vec<Cell>, Error> {
    let mut jobs = Vec::new();
    for (c, case) in cases.iter().enumerate() {
        let n = if case.deterministic() { 1 } else { seeds };
        for &kind in kinds {
            for s in 0..n {
                jobs.push((c, kind, seed0 + s));
            }
        }
    }
    let u_max = base.controller.thrusters.u_max;
    let results = parallel_map(&jobs, |&(c, kind, seed)| {
        let mut s = base.clone();
        s.link = cases[c].link.clone();
        s.link.seed = seed;
        let started = Instant::now();
        let run = s.run_linked(kind, false)?;
        let m = &run.metrics;
        Ok::<_, Error>(Outcome {
            seed,
            docked: docked(m, u_max),
            final_position_error: m.final_position_error,
            final_velocity_error: m.final_velocity_error,
            bits_per_second: m.bits_per_second,
            solves: m.solves,
            solver_failures: m.solver_failures,
            lost_samples: m.lost_samples,
            max_abs_thrust: m.max_abs_thrust,
            seconds: started.elapsed().as_secs_f64(),
        })
    });
    let mut outcomes = jobs.iter().zip(results);
    let ticks = base.steps().max(1) as f64;
    let mut cells = Vec::new();
    for (c, case) in cases.iter().enumerate() {
        for &kind in kinds {
            let n = if case.deterministic() { 1 } else { seeds } as usize;
            let runs = outcomes
                .by_ref()
                .take(n)
                .map(|(job, r)| {
                    debug_assert_eq!((job.0, job.1), (c, kind));
                    r
                })
                .collect::<Result<Vec<_>, _>>()?;
            cells.push(summarise(case, kind, runs, ticks));
        }
    }
    Ok(cells)
}

fn summarise(case: &LinkCase, kind: ControllerKind, runs: Vec<Outcome>, ticks: f64) -> Cell {
    let n = runs.len().max(1) as f64;
    let pos: Vec<f64> = runs.iter().map(|r| r.final_position_error).collect();
    let vel: Vec<f64> = runs.iter().map(|r| r.final_velocity_error).collect();
    let mean = |f: fn(&Outcome) -> f64| runs.iter().map(f).sum::<f64>() / n;
    Cell {
        case: case.name.clone(),
        controller: kind.as_str(),
        deterministic: case.deterministic(),
        runs: runs.len(),
        success_rate: runs.iter().filter(|r| r.docked).count() as f64 / n,
        position_error_median: percentile(&pos, 0.5),
        position_error_p95: percentile(&pos, 0.95),
        velocity_error_median: percentile(&vel, 0.5),
        velocity_error_p95: percentile(&vel, 0.95),
        bits_per_second_mean: mean(|r| r.bits_per_second),
        solves_mean: mean(|r| r.solves as f64),
        lost_fraction_mean: mean(|r| r.lost_samples as f64) / ticks,
        max_abs_thrust: runs.iter().map(|r| r.max_abs_thrust).fold(0.0, f64::max),
        seconds_per_run: mean(|r| r.seconds),
        outcomes: runs,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.5), 50.0);
        assert_eq!(percentile(&v, 0.95), 95.0);
        assert_eq!(percentile(&[3.0], 0.95), 3.0);
        assert!(percentile(&[], 0.5).is_nan());
    }

    #[test]
    fn default_cases_cover_the_grid() {
        let c = default_cases(
            &[0.0, 0.1, 0.3],
            &[0.0, 0.2, 0.5],
            Some((0.1, 50.0)),
            &[5400.0],
        );
        assert_eq!(c.len(), 11);
        assert!(c[0].deterministic() && c[0].link.is_ideal());
        assert!(!c[1].deterministic());
        assert!((c[9].link.loss.mean_loss() - 0.1).abs() < 1e-12);
        assert_eq!(c[10].link.bandwidth, 5400.0);
    }
}
