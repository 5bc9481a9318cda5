//! Metrics of a docking run (SPEC §9), computed from the tick log on the true state.

use crate::docking::ControllerStats;
use crate::frames::state_difference;
use crate::model::{State, STATE_NAMES};
use crate::thrusters::{Thrust, Wrench};
use serde::Serialize;
use std::collections::BTreeMap;

/// One tick of a run: the state at `t`, the command applied over `[t, t + dt)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    pub t: f64,
    /// True plant state at `t`.
    pub x: State,
    pub x_d: State,
    pub thrust: Thrust,
    pub tau: Wrench,
    pub triggered: bool,
    pub local_mode: bool,
    /// State the controller saw.
    pub x_q: State,
}

/// Median, 99th percentile and maximum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Spread {
    pub median: f64,
    pub p99: f64,
    pub max: f64,
}

impl Spread {
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Self {
            median: at(0.5),
            p99: at(0.99),
            max: v[v.len() - 1],
        }
    }
}

/// Minimum, mean and maximum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Range {
    pub min: f64,
    pub mean: f64,
    pub max: f64,
}

/// The summary of one controller's run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// What the controller was fed: `quantized <frame>` or `exact`.
    pub feedback: String,
    /// Per-channel MSE `(1/T) int e^2 dt` on the true state (mean over ticks).
    pub mse: BTreeMap<&'static str, f64>,
    pub mse_position_mean: f64,
    pub mse_velocity_mean: f64,
    pub solves: u64,
    pub transmissions: u64,
    pub transmitted_bits: u64,
    /// Transmitted bits per simulated second.
    pub bits_per_second: f64,
    pub final_position_error: f64,
    pub final_velocity_error: f64,
    pub final_heading_error: f64,
    pub max_abs_thrust: f64,
    pub solver_failures: u64,
    pub solve_time_us: Spread,
    pub trigger_interval_s: Range,
    /// Theoretical minimum interval gamma T (Theorem 1), s.
    pub trigger_interval_bound_s: f64,
    pub trigger_causes: BTreeMap<&'static str, u64>,
    pub local_mode_ticks: u64,
    pub terminal_slack_active: u64,
    pub sqp_iterations_mean: f64,
    /// Of the SQP iterations per solve, the adjoint ones (0 below
    /// `nmpc.adjoint_iterations_min_horizon`).
    pub adjoint_iterations_mean: f64,
    /// `sum_k |U_{k+1} - U_k|` over thrusters, N.
    pub thrust_total_variation: f64,
    /// Fraction of ticks with a thruster within 0.1 % of its bound.
    pub saturated_fraction: f64,
    /// `sum_k U_k' U_k dt`, N^2 s.
    pub thrust_energy: f64,
    /// Samples lost (non-finite or not delivered), frozen, rejected by the
    /// plausibility gate, re-acquired, and ticks run on a dead-reckoned state.
    pub lost_samples: u64,
    pub frozen_samples: u64,
    pub rejected_samples: u64,
    pub reacquired_samples: u64,
    pub dead_reckoned_ticks: u64,
}

/// Inputs of [`Metrics::compute`] beyond the log.
pub struct RunFacts<'a> {
    pub feedback: String,
    pub stats: &'a ControllerStats,
    pub transmissions: u64,
    pub transmitted_bits: u64,
    pub dt: f64,
    pub u_max: f64,
    pub min_interval: f64,
    /// State and reference at the end of the run.
    pub x_end: State,
    pub x_d_end: State,
}

impl Metrics {
    pub fn compute(log: &[TickRecord], facts: &RunFacts) -> Self {
        let n = log.len().max(1) as f64;
        let mut sq = [0.0; 8];
        let mut tv = 0.0;
        let mut saturated = 0usize;
        let mut energy = 0.0;
        let mut max_thrust = 0.0_f64;
        for (k, rec) in log.iter().enumerate() {
            let e = state_difference(&rec.x_d, &rec.x);
            for i in 0..8 {
                sq[i] += e[i] * e[i];
            }
            max_thrust = max_thrust.max(rec.thrust.amax());
            if rec.thrust.amax() >= facts.u_max * 0.999 {
                saturated += 1;
            }
            energy += rec.thrust.norm_squared() * facts.dt;
            if k > 0 {
                tv += (rec.thrust - log[k - 1].thrust).abs().sum();
            }
        }
        let mse: [f64; 8] = sq.map(|s| s / n);
        let e_end = state_difference(&facts.x_d_end, &facts.x_end);
        let ticks: Vec<u64> = facts.stats.triggers.iter().map(|t| t.0).collect();
        let intervals: Vec<f64> = ticks
            .windows(2)
            .map(|w| (w[1] - w[0]) as f64 * facts.dt)
            .collect();
        let trigger_interval_s = if intervals.is_empty() {
            Range::default()
        } else {
            Range {
                min: intervals.iter().cloned().fold(f64::INFINITY, f64::min),
                mean: intervals.iter().sum::<f64>() / intervals.len() as f64,
                max: intervals.iter().cloned().fold(0.0, f64::max),
            }
        };
        let mut causes = BTreeMap::new();
        for (_, c) in &facts.stats.triggers {
            *causes.entry(c.as_str()).or_insert(0) += 1;
        }
        let duration = n * facts.dt;
        let per_solve = |count: u64| {
            if facts.stats.solves > 0 {
                count as f64 / facts.stats.solves as f64
            } else {
                0.0
            }
        };
        Self {
            feedback: facts.feedback.clone(),
            mse: STATE_NAMES.iter().cloned().zip(mse).collect(),
            mse_position_mean: mse[..4].iter().sum::<f64>() / 4.0,
            mse_velocity_mean: mse[4..].iter().sum::<f64>() / 4.0,
            solves: facts.stats.solves,
            transmissions: facts.transmissions,
            transmitted_bits: facts.transmitted_bits,
            bits_per_second: facts.transmitted_bits as f64 / duration,
            final_position_error: e_end.fixed_rows::<3>(0).norm(),
            final_velocity_error: e_end.fixed_rows::<3>(4).norm(),
            final_heading_error: e_end[3].abs(),
            max_abs_thrust: max_thrust,
            solver_failures: facts.stats.solver_failures,
            solve_time_us: Spread::of(&facts.stats.solve_time_us),
            trigger_interval_s,
            trigger_interval_bound_s: facts.min_interval,
            trigger_causes: causes,
            local_mode_ticks: facts.stats.local_ticks,
            terminal_slack_active: facts.stats.terminal_slack_active,
            sqp_iterations_mean: per_solve(facts.stats.sqp_iterations),
            adjoint_iterations_mean: per_solve(facts.stats.adjoint_iterations),
            thrust_total_variation: tv,
            saturated_fraction: saturated as f64 / n,
            thrust_energy: energy,
            lost_samples: facts.stats.measurement.lost,
            frozen_samples: facts.stats.measurement.frozen,
            rejected_samples: facts.stats.measurement.rejected,
            reacquired_samples: facts.stats.measurement.reacquired,
            dead_reckoned_ticks: facts.stats.measurement.dead_reckoned,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_picks_order_statistics() {
        let v: Vec<f64> = (1..=101).map(|i| i as f64).collect();
        let s = Spread::of(&v);
        assert_eq!((s.median, s.p99, s.max), (51.0, 100.0, 101.0));
        // The nearest rank, not the rank rounded down: of 26 solves (ETQMPC on
        // exact feedback at N = 100) the p99 is the longest (rank 24.75 -> 25).
        let few: Vec<f64> = (1..=26).map(|i| i as f64).collect();
        assert_eq!(Spread::of(&few).p99, 26.0);
        assert_eq!(Spread::of(&[]), Spread::default());
    }

    #[test]
    fn mse_is_mean_of_squared_errors() {
        let mut log = Vec::new();
        for k in 0..4 {
            let mut x = State::zeros();
            x[0] = k as f64 * 0.1; // errors 0, 0.1, 0.2, 0.3
            log.push(TickRecord {
                t: k as f64 * 0.01,
                x,
                x_d: State::zeros(),
                thrust: Thrust::from_element(if k == 2 { 500.0 } else { 10.0 }),
                tau: Wrench::zeros(),
                triggered: false,
                local_mode: false,
                x_q: x,
            });
        }
        let stats = ControllerStats::default();
        let m = Metrics::compute(
            &log,
            &RunFacts {
                feedback: "exact".into(),
                stats: &stats,
                transmissions: 0,
                transmitted_bits: 0,
                dt: 0.01,
                u_max: 500.0,
                min_interval: 0.0,
                x_end: State::zeros(),
                x_d_end: State::zeros(),
            },
        );
        assert!((m.mse["x"] - (0.01 + 0.04 + 0.09) / 4.0).abs() < 1e-15);
        assert_eq!(m.max_abs_thrust, 500.0);
        assert!((m.saturated_fraction - 0.25).abs() < 1e-15);
        assert!((m.thrust_total_variation - 6.0 * 490.0 * 2.0).abs() < 1e-9);
    }
}
