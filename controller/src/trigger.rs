//! The event-triggering mechanism (SPEC §6, paper eqs. 22-23, Theorem 1).
//!
//! After a solve at `t_k` the controller applies the planned thrust open loop
//! while the quantized state stays within `sigma` (in the W-norm) of the
//! predicted optimal trajectory; a new solve is due when the deviation reaches
//! `sigma`, when the plan runs out (`j = N`), or at the first tick after the
//! dual-mode local law hands back.

use crate::error::{self, ConfigError};
use crate::frames::state_difference;
use crate::model::State;
use serde::{Deserialize, Serialize};

/// Which norm measures the prediction deviation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TriggerWeight {
    /// `W = I` (default): sigma is in metres, radians, m/s and rad/s alike.
    Identity,
    /// `W = P`, the paper's literal norm. With P's entries of 1e5-1e7 it fires on
    /// nearly every tick at sigma = 0.006 (SPEC §6).
    Terminal,
}

/// Trigger settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TriggerSettings {
    /// Trigger level sigma (default 0.006), > 0.
    pub sigma: f64,
    /// Norm of the deviation (default `identity`).
    pub weight: TriggerWeight,
    /// gamma in (0, 1): the reported theoretical minimum interval is gamma T (default 0.5).
    pub gamma: f64,
}

impl Default for TriggerSettings {
    fn default() -> Self {
        Self {
            sigma: 0.006,
            weight: TriggerWeight::Identity,
            gamma: 0.5,
        }
    }
}

impl TriggerSettings {
    pub fn validate(&self) -> Result<(), ConfigError> {
        error::positive("sigma", self.sigma, 1e6)?;
        error::in_open_range("gamma", self.gamma, 0.0, 1.0)
    }
}

/// Why a solve was started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TriggerCause {
    /// No plan yet (the first solve, or after a failure left none).
    NoPlan,
    /// `||X_q - Xhat*||_W >= sigma`.
    Deviation,
    /// The plan's horizon is used up (`j = N`).
    HorizonExpiry,
    /// First tick after the dual-mode local law handed back.
    LocalModeExit,
    /// Periodic MPC: every tick.
    Periodic,
}

impl TriggerCause {
    pub fn as_str(&self) -> &'static str {
        match self {
            TriggerCause::NoPlan => "no_plan",
            TriggerCause::Deviation => "deviation",
            TriggerCause::HorizonExpiry => "horizon_expiry",
            TriggerCause::LocalModeExit => "local_mode_exit",
            TriggerCause::Periodic => "periodic",
        }
    }
}

/// Trigger state: ticks since the last solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventTrigger {
    settings: TriggerSettings,
    weights: [f64; 8],
    /// Ticks elapsed since the plan was made (index into the plan).
    elapsed: usize,
    has_plan: bool,
    local_mode: bool,
}

impl EventTrigger {
    /// `terminal_weight` is the NMPC's P (used when `weight = terminal`).
    pub fn new(settings: TriggerSettings, terminal_weight: &[f64; 8]) -> Result<Self, ConfigError> {
        settings.validate()?;
        let weights = match settings.weight {
            TriggerWeight::Identity => [1.0; 8],
            TriggerWeight::Terminal => *terminal_weight,
        };
        Ok(Self {
            settings,
            weights,
            elapsed: 0,
            has_plan: false,
            local_mode: false,
        })
    }

    pub fn settings(&self) -> &TriggerSettings {
        &self.settings
    }

    /// Whether `saved`, a deserialized copy, is a state of a trigger built like
    /// this one after `ticks` control ticks: the same settings and weights, and a
    /// plan no older than the ticks run (its age grows by at most one a tick). The
    /// error names the field.
    pub fn check_restorable(&self, saved: &EventTrigger, ticks: u64) -> Result<(), ConfigError> {
        if saved.settings != self.settings {
            return Err(ConfigError::new(
                "settings",
                "trigger settings differ from this controller's",
            ));
        }
        error::first_broken(
            [
                ("weights", error::same_bits(&saved.weights, &self.weights)),
                ("elapsed", saved.elapsed as u64 <= ticks),
            ],
            &format!("is no state of this trigger after {ticks} ticks"),
        )
    }

    /// `||X_q - Xhat*||_W` (heading wrapped).
    pub fn deviation(&self, xq: &State, predicted: &State) -> f64 {
        let d = state_difference(xq, predicted);
        d.iter()
            .zip(self.weights.iter())
            .map(|(di, wi)| wi * di * di)
            .sum::<f64>()
            .sqrt()
    }

    /// Decide at this tick whether to solve. `predicted` is the last plan's state
    /// trajectory (N+1 entries) and `horizon` its N.
    pub fn check(&self, xq: &State, predicted: &[State], horizon: usize) -> Option<TriggerCause> {
        if self.local_mode {
            return Some(TriggerCause::LocalModeExit);
        }
        if !self.has_plan {
            return Some(TriggerCause::NoPlan);
        }
        if self.elapsed >= horizon {
            return Some(TriggerCause::HorizonExpiry);
        }
        if self.deviation(xq, &predicted[self.elapsed]) >= self.settings.sigma {
            return Some(TriggerCause::Deviation);
        }
        None
    }

    /// Ticks since the plan was made, whatever ran in them (its entries, or
    /// the local law): the index of the plan entry for this tick, and the
    /// shift of the next solve's warm start (SPEC §5).
    pub fn elapsed(&self) -> usize {
        self.elapsed
    }

    /// A solve succeeded at this tick.
    pub fn plan_made(&mut self) {
        self.has_plan = true;
        self.local_mode = false;
        self.elapsed = 0;
    }

    /// The plan entry for this tick was applied.
    pub fn advance(&mut self) {
        self.elapsed += 1;
    }

    /// The local law ran this tick: the next NMPC tick must solve afresh, and
    /// the plan, its warm start, is a tick older.
    pub fn enter_local_mode(&mut self) {
        self.local_mode = true;
        self.elapsed += 1;
    }

    /// Drop the plan (a failure left none usable); the local law runs this
    /// tick, which the plan's age counts as well.
    pub fn drop_plan(&mut self) {
        self.has_plan = false;
        self.elapsed += 1;
    }

    /// Theoretical minimum interval `gamma T` (Theorem 1), s.
    pub fn min_interval(&self, horizon: usize, dt: f64) -> f64 {
        self.settings.gamma * horizon as f64 * dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(n: usize) -> Vec<State> {
        (0..=n)
            .map(|k| State::from_element(0.01 * k as f64))
            .collect()
    }

    #[test]
    fn fires_on_deviation_horizon_and_local_exit() {
        let mut t = EventTrigger::new(TriggerSettings::default(), &[1.0; 8]).unwrap();
        let p = plan(5);
        assert_eq!(t.check(&p[0], &p, 5), Some(TriggerCause::NoPlan));
        t.plan_made();
        for j in 0..5 {
            // On the prediction: no trigger.
            assert_eq!(t.check(&p[j], &p, 5), None);
            t.advance();
        }
        assert_eq!(t.check(&p[5], &p, 5), Some(TriggerCause::HorizonExpiry));
        t.plan_made();
        // A deviation of exactly sigma in one channel fires (>=).
        let mut x = p[0];
        x[0] += 0.006;
        assert_eq!(t.check(&x, &p, 5), Some(TriggerCause::Deviation));
        x[0] -= 0.0001;
        assert_eq!(t.check(&x, &p, 5), None);
        t.enter_local_mode();
        assert_eq!(t.check(&p[0], &p, 5), Some(TriggerCause::LocalModeExit));
    }

    #[test]
    fn the_plan_ages_through_the_local_law() {
        // SPEC §5: the warm start is the plan shifted by the ticks since it was
        // made, and a failed solve keeps it only while it lasts. Ticks under the
        // local law count: before, the age froze when the local law took over,
        // so a solve 40 ticks later shifted its warm start by 2.
        let mut t = EventTrigger::new(TriggerSettings::default(), &[1.0; 8]).unwrap();
        t.plan_made();
        t.advance();
        t.advance();
        for _ in 0..40 {
            t.enter_local_mode();
        }
        assert_eq!(t.elapsed(), 42);
        let p = plan(5);
        assert_eq!(t.check(&p[0], &p, 5), Some(TriggerCause::LocalModeExit));
        t.drop_plan();
        assert_eq!(t.elapsed(), 43);
        t.plan_made();
        assert_eq!(t.elapsed(), 0);
    }

    #[test]
    fn heading_deviation_is_wrapped() {
        let t = EventTrigger::new(TriggerSettings::default(), &[1.0; 8]).unwrap();
        let a = State::zeros();
        let mut b = State::zeros();
        b[3] = 2.0 * std::f64::consts::PI + 1e-4;
        assert!((t.deviation(&a, &b) - 1e-4).abs() < 1e-9);
    }

    #[test]
    fn terminal_weight_scales_deviation() {
        let p = [2e5, 2e6, 2e5, 1e7, 10.0, 10.0, 10.0, 10.0];
        let s = TriggerSettings {
            weight: TriggerWeight::Terminal,
            ..Default::default()
        };
        let t = EventTrigger::new(s, &p).unwrap();
        let mut x = State::zeros();
        x[0] = 1e-3;
        assert!((t.deviation(&x, &State::zeros()) - (2e5f64).sqrt() * 1e-3).abs() < 1e-12);
    }

    #[test]
    fn invalid_sigma_names_field() {
        let s = TriggerSettings {
            sigma: -1.0,
            ..Default::default()
        };
        assert_eq!(EventTrigger::new(s, &[1.0; 8]).unwrap_err().field, "sigma");
    }
}
