//! Measurement and solver faults (issue #7).
//!
//! [`MeasurementGuard`] sits in front of the feedback channel and classifies each
//! measured sample before the quantizer sees it:
//!
//! - **lost**: a non-finite entry (state or dock) — the feedback holds, as before;
//! - **frozen**: the whole measured vector is bit-identical to the previous
//!   `frozen_after` samples (a stuck sensor or navigation computer); treated as lost.
//!   A master holding its inputs over a communication step of several ticks
//!   presents one sample: its later ticks go through [`MeasurementGuard::check_held`],
//!   which does not count them (an FMU step of more than `frozen_after` ticks took
//!   its own held inputs for a frozen sensor);
//! - **rejected**: the plausibility gate fails — the sample is further from the last
//!   accepted one than the vehicle can physically move in the time between them:
//!
//!   | channels  | bound on the innovation against the last accepted sample (Δt since it) |
//!   |-----------|-------------------------------------------------------------------------|
//!   | x, y, z   | `‖Δp‖ <= max_speed Δt + position_margin`                                 |
//!   | psi       | `|wrap(Δpsi)| <= max_yaw_rate Δt + heading_margin`                       |
//!   | u, v, w   | `‖Δν‖ <= max_acceleration Δt + velocity_margin`                          |
//!   | r         | `|Δr| <= max_yaw_acceleration Δt + yaw_rate_margin`                      |
//!
//!   Re-acquire rule: rejected samples that are plausible against one another (the
//!   same gate, applied sample to sample) form a candidate track; once
//!   `reacquire_after` consecutive rejected samples agree, the newest is accepted and
//!   becomes the new reference, so a real persistent jump (a navigation fix
//!   correction) is accepted after `reacquire_after` ticks while isolated outliers
//!   never are.
//!
//! For every sample not accepted the controller substitutes a dead-reckoned state
//! (the nominal model stepped one tick from the state the law used last, under the
//! thrust applied), for at most `max_dead_reckoning` consecutive ticks; after that
//! (or with `dead_reckoning = false`) it holds the last state. Every rejection is
//! counted; nothing here can make a command non-finite (the controller's sanitizer
//! clamps every thrust anyway).
//!
//! [`SolverFaults`] makes chosen NMPC solves fail at the `DockingController` level,
//! for tests of the SPEC §5 fallback (the NMPC itself is untouched).

use crate::error::{self, ConfigError};
use crate::frames::wrap_angle;
use crate::model::{State, PSI, R};
use crate::nmpc::SolveFailure;
use serde::{Deserialize, Serialize};

/// Settings of the measurement guard (defaults sized for the SPEC §2 vehicle:
/// its velocity box is 2.5/2/2 m/s and 1 rad/s, six 500 N thrusters give at most
/// about 5 m/s^2 and 30 rad/s^2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeasurementSettings {
    /// Reject implausible samples (default true).
    pub gate: bool,
    /// Largest speed the vehicle can have, m/s (default 4), in (0, 100].
    pub max_speed: f64,
    /// Largest linear acceleration, m/s^2 (default 10), in (0, 1000].
    pub max_acceleration: f64,
    /// Largest yaw rate, rad/s (default 2), in (0, 100].
    pub max_yaw_rate: f64,
    /// Largest yaw acceleration, rad/s^2 (default 50), in (0, 10000].
    pub max_yaw_acceleration: f64,
    /// Allowance for sensor noise and quantization on the position, m (default 0.1), in [0, 100].
    pub position_margin: f64,
    /// Allowance on the heading, rad (default 0.1), in [0, 3.2].
    pub heading_margin: f64,
    /// Allowance on the linear velocities, m/s (default 0.2), in [0, 100].
    pub velocity_margin: f64,
    /// Allowance on the yaw rate, rad/s (default 0.2), in [0, 100].
    pub yaw_rate_margin: f64,
    /// Consecutive mutually consistent rejected samples after which the newest is
    /// accepted (re-acquire) (default 20), in [1, 100000].
    pub reacquire_after: usize,
    /// Samples bit-identical to their predecessor after which the sensor is taken
    /// as frozen (default 20, i.e. 0.2 s at 100 Hz; 0 turns the check off), in
    /// [0, 100000]. On a delta-coded quantized stream a vehicle at rest repeats
    /// values legitimately: turn it off for station keeping at rest.
    pub frozen_after: usize,
    /// Substitute the nominal model's one-tick prediction for a sample that was not
    /// accepted (default true); false holds the last state.
    pub dead_reckoning: bool,
    /// Longest run of consecutive dead-reckoned ticks, after which the estimate is
    /// held (default 100), in [0, 100000].
    pub max_dead_reckoning: usize,
}

/// The default `frozen_after`: 0.2 s of bit-identical samples at 100 Hz.
pub const DEFAULT_FROZEN_AFTER: usize = 20;

impl Default for MeasurementSettings {
    fn default() -> Self {
        Self {
            gate: true,
            max_speed: 4.0,
            max_acceleration: 10.0,
            max_yaw_rate: 2.0,
            max_yaw_acceleration: 50.0,
            position_margin: 0.1,
            heading_margin: 0.1,
            velocity_margin: 0.2,
            yaw_rate_margin: 0.2,
            reacquire_after: 20,
            frozen_after: DEFAULT_FROZEN_AFTER,
            dead_reckoning: true,
            max_dead_reckoning: 100,
        }
    }
}

impl MeasurementSettings {
    pub fn validate(&self) -> Result<(), ConfigError> {
        error::positive("max_speed", self.max_speed, 100.0)?;
        error::positive("max_acceleration", self.max_acceleration, 1000.0)?;
        error::positive("max_yaw_rate", self.max_yaw_rate, 100.0)?;
        error::positive("max_yaw_acceleration", self.max_yaw_acceleration, 1e4)?;
        error::in_range("position_margin", self.position_margin, 0.0, 100.0)?;
        error::in_range("heading_margin", self.heading_margin, 0.0, 3.2)?;
        error::in_range("velocity_margin", self.velocity_margin, 0.0, 100.0)?;
        error::in_range("yaw_rate_margin", self.yaw_rate_margin, 0.0, 100.0)?;
        error::int_in_range("reacquire_after", self.reacquire_after, 1, 100_000)?;
        error::int_in_range("frozen_after", self.frozen_after, 0, 100_000)?;
        error::int_in_range("max_dead_reckoning", self.max_dead_reckoning, 0, 100_000)
    }

    /// Whether `b`, observed `dt` seconds after `a`, is physically reachable from it.
    pub fn plausible(&self, a: &State, b: &State, dt: f64) -> bool {
        let d = b - a;
        let pos = d.fixed_rows::<3>(0).norm();
        let vel = d.fixed_rows::<3>(4).norm();
        pos <= self.max_speed * dt + self.position_margin
            && wrap_angle(d[PSI]).abs() <= self.max_yaw_rate * dt + self.heading_margin
            && vel <= self.max_acceleration * dt + self.velocity_margin
            && d[R].abs() <= self.max_yaw_acceleration * dt + self.yaw_rate_margin
    }
}

/// What the guard made of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SampleStatus {
    /// Passed to the feedback channel.
    #[default]
    Accepted,
    /// Accepted by the re-acquire rule after a run of rejections.
    Reacquired,
    /// Non-finite entry: lost.
    Lost,
    /// Whole vector stuck for `frozen_after` samples.
    Frozen,
    /// Failed the plausibility gate.
    Rejected,
}

impl SampleStatus {
    /// The sample reaches the feedback channel.
    pub fn accepted(&self) -> bool {
        matches!(self, SampleStatus::Accepted | SampleStatus::Reacquired)
    }
}

/// Counters of the guard since construction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GuardStats {
    /// Samples with a non-finite entry.
    pub lost: u64,
    /// Samples taken as frozen.
    pub frozen: u64,
    /// Samples rejected by the plausibility gate.
    pub rejected: u64,
    /// Re-acquisitions (accepted after a run of rejections).
    pub reacquired: u64,
    /// Ticks on which a dead-reckoned state replaced the sample.
    pub dead_reckoned: u64,
}

/// The measurement guard: classifies samples (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasurementGuard {
    settings: MeasurementSettings,
    /// Last accepted sample and its time (none yet: the first finite sample is accepted).
    accepted: Option<(State, f64)>,
    /// Previous finite sample and how many samples in a row equalled it.
    previous: Option<State>,
    repeats: usize,
    /// Candidate track of rejected samples: newest sample, its time, length.
    candidate: Option<(State, f64, usize)>,
    /// Consecutive ticks without an accepted sample.
    outage: usize,
    stats: GuardStats,
}

impl MeasurementGuard {
    pub fn new(settings: MeasurementSettings) -> Result<Self, ConfigError> {
        settings.validate()?;
        Ok(Self {
            settings,
            accepted: None,
            previous: None,
            repeats: 0,
            candidate: None,
            outage: 0,
            stats: GuardStats::default(),
        })
    }

    pub fn settings(&self) -> &MeasurementSettings {
        &self.settings
    }

    pub fn stats(&self) -> &GuardStats {
        &self.stats
    }

    /// Whether `saved`, a deserialized copy, is a state of a guard built like
    /// this one after `ticks` samples (one per control tick): the same settings,
    /// finite remembered samples and times, and runs and counters no longer than
    /// the ticks. The error names the field.
    pub fn check_restorable(
        &self,
        saved: &MeasurementGuard,
        ticks: u64,
    ) -> Result<(), ConfigError> {
        if saved.settings != self.settings {
            return Err(ConfigError::new(
                "settings",
                "measurement guard settings differ from this controller's",
            ));
        }
        let sample_ok = |x: &State, t: f64| error::all_finite(x.as_slice()) && t.is_finite();
        let within = |n: usize| n as u64 <= ticks;
        let st = &saved.stats;
        error::first_broken(
            [
                (
                    "accepted",
                    saved
                        .accepted
                        .as_ref()
                        .map_or(true, |(x, t)| sample_ok(x, *t)),
                ),
                (
                    "previous",
                    saved.previous.as_ref().map_or(true, |x| sample_ok(x, 0.0)),
                ),
                ("repeats", within(saved.repeats)),
                (
                    "candidate",
                    saved
                        .candidate
                        .as_ref()
                        .map_or(true, |(x, t, len)| sample_ok(x, *t) && within(*len)),
                ),
                ("outage", within(saved.outage)),
                (
                    "stats",
                    [
                        st.lost,
                        st.frozen,
                        st.rejected,
                        st.reacquired,
                        st.dead_reckoned,
                    ]
                    .iter()
                    .all(|&n| n <= ticks),
                ),
            ],
            &format!("is no state of this measurement guard after {ticks} ticks"),
        )
    }

    /// Consecutive ticks without an accepted sample so far.
    pub fn outage(&self) -> usize {
        self.outage
    }

    /// Classify the sample `x` measured at `t`; `finite` also covers the dock input.
    pub fn check(&mut self, t: f64, x: &State, finite: bool) -> SampleStatus {
        self.check_sample(t, x, finite, false)
    }

    /// [`Self::check`] for a later tick of the same sample: the inputs a master
    /// holds over a communication step of several ticks. A bit-identical repeat
    /// does not count toward `frozen_after` (it is no new sample from a stuck
    /// sensor); anything else is classified as by `check`.
    pub fn check_held(&mut self, t: f64, x: &State, finite: bool) -> SampleStatus {
        self.check_sample(t, x, finite, true)
    }

    fn check_sample(&mut self, t: f64, x: &State, finite: bool, held: bool) -> SampleStatus {
        let status = self.classify(t, x, finite, held);
        match status {
            SampleStatus::Lost => self.stats.lost += 1,
            SampleStatus::Frozen => self.stats.frozen += 1,
            SampleStatus::Rejected => self.stats.rejected += 1,
            SampleStatus::Reacquired => self.stats.reacquired += 1,
            SampleStatus::Accepted => {}
        }
        if status.accepted() {
            // A bit-identical repeat (a master holding its inputs over a step of
            // several ticks) carries no news: keep the time the value was first
            // seen, so the gate allows the motion of the whole interval.
            let since = match self.accepted {
                Some((a, ta)) if a == *x => ta,
                _ => t,
            };
            self.accepted = Some((*x, since));
            self.candidate = None;
            self.outage = 0;
        } else {
            self.outage += 1;
        }
        status
    }

    fn classify(&mut self, t: f64, x: &State, finite: bool, held: bool) -> SampleStatus {
        if !finite || !x.iter().all(|v| v.is_finite()) {
            return SampleStatus::Lost;
        }
        let same = self.previous.as_ref() == Some(x);
        self.repeats = match (same, held) {
            (true, false) => self.repeats + 1,
            (true, true) => self.repeats,
            (false, _) => 0,
        };
        self.previous = Some(*x);
        let n = self.settings.frozen_after;
        if n > 0 && self.repeats >= n {
            return SampleStatus::Frozen;
        }
        let plausible = match self.accepted {
            None => true,
            Some((a, ta)) => self.settings.plausible(&a, x, t - ta),
        };
        if !self.settings.gate || plausible {
            return SampleStatus::Accepted;
        }
        // Rejected: extend or restart the candidate track. A bit-identical repeat
        // carries no news and does not lengthen the track.
        let len = match self.candidate {
            Some((c, _, len)) if same && c == *x => len,
            Some((c, tc, len)) if self.settings.plausible(&c, x, t - tc) => len + 1,
            _ => 1,
        };
        self.candidate = Some((*x, t, len));
        if len >= self.settings.reacquire_after {
            SampleStatus::Reacquired
        } else {
            SampleStatus::Rejected
        }
    }

    /// Whether a dead-reckoned state should replace this tick's sample.
    pub fn dead_reckon(&mut self) -> bool {
        let ok = self.settings.dead_reckoning && self.outage <= self.settings.max_dead_reckoning;
        if ok {
            self.stats.dead_reckoned += 1;
        }
        ok
    }
}

/// Which failure an injected solver fault reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InjectedFault {
    /// The QP solver reports the problem primal infeasible.
    Infeasible,
    /// The QP solver stops at its iteration cap.
    MaxIterations,
    /// Non-finite numbers in the iterate.
    NonFinite,
}

impl InjectedFault {
    pub fn failure(&self) -> SolveFailure {
        use crate::nmpc::qp::QpStatus;
        match self {
            InjectedFault::Infeasible => SolveFailure::Qp(QpStatus::Infeasible),
            InjectedFault::MaxIterations => SolveFailure::Qp(QpStatus::MaxIterations),
            InjectedFault::NonFinite => SolveFailure::NonFinite,
        }
    }
}

/// A schedule of injected solver failures: the next `next` solves fail, and after
/// them every `every`-th solve (0: none).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SolverFaults {
    pub next: u64,
    pub every: u64,
    pub fault: Option<InjectedFault>,
    /// Solves seen since the schedule was set.
    seen: u64,
}

impl SolverFaults {
    pub fn new(fault: InjectedFault, next: u64, every: u64) -> Self {
        Self {
            next,
            every,
            fault: Some(fault),
            seen: 0,
        }
    }

    /// Called once per solve: the failure to report instead of solving, if any.
    pub fn take(&mut self) -> Option<SolveFailure> {
        let fault = self.fault?;
        self.seen += 1;
        if self.next > 0 {
            self.next -= 1;
            return Some(fault.failure());
        }
        (self.every > 0 && self.seen % self.every == 0).then(|| fault.failure())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64) -> State {
        let mut s = State::zeros();
        s[0] = x;
        s[4] = 0.5;
        s
    }

    #[test]
    fn defaults_validate_and_bad_values_name_the_field() {
        MeasurementSettings::default().validate().unwrap();
        let bad = |f: fn(&mut MeasurementSettings)| {
            let mut s = MeasurementSettings::default();
            f(&mut s);
            s.validate().unwrap_err()
        };
        assert_eq!(bad(|s| s.max_speed = 0.0).field, "max_speed");
        assert_eq!(bad(|s| s.max_speed = f64::NAN).field, "max_speed");
        let e = bad(|s| s.position_margin = -1.0);
        assert_eq!(e.field, "position_margin");
        assert!(e.message.contains("[0, 100]"), "{e}");
        assert_eq!(bad(|s| s.reacquire_after = 0).field, "reacquire_after");
    }

    #[test]
    fn a_ten_metre_outlier_is_rejected_and_motion_is_not() {
        let mut g = MeasurementGuard::new(MeasurementSettings::default()).unwrap();
        let dt = 0.01;
        // 0.5 m/s motion: accepted.
        for k in 1..=10 {
            assert_eq!(
                g.check(k as f64 * dt, &at(0.005 * k as f64), true),
                SampleStatus::Accepted
            );
        }
        // One sample 10 m off: rejected, counted; the next good one is accepted.
        assert_eq!(g.check(0.11, &at(10.055), true), SampleStatus::Rejected);
        assert_eq!(g.check(0.12, &at(0.06), true), SampleStatus::Accepted);
        assert_eq!(g.stats().rejected, 1);
        // A heading outlier (wrapped) and a velocity outlier.
        let mut s = at(0.065);
        s[PSI] = 2.0;
        assert_eq!(g.check(0.13, &s, true), SampleStatus::Rejected);
        let mut s = at(0.065);
        s[5] = 3.0;
        assert_eq!(g.check(0.13, &s, true), SampleStatus::Rejected);
        // A heading that wraps by 2 pi is no jump.
        let mut s = at(0.065);
        s[PSI] = 2.0 * std::f64::consts::PI;
        assert_eq!(g.check(0.13, &s, true), SampleStatus::Accepted);
    }

    #[test]
    fn a_held_sample_allows_the_motion_of_the_whole_hold() {
        // A master holding its inputs over 5 ticks: the next sample carries 5 ticks
        // of motion (here 0.35 m/s of velocity change, over the 0.3 m/s one tick
        // allows) and must be judged against the 0.05 s since the value first came.
        let mut g = MeasurementGuard::new(MeasurementSettings::default()).unwrap();
        let held = at(0.0);
        for k in 0..5 {
            assert_eq!(
                g.check(k as f64 * 0.01, &held, true),
                SampleStatus::Accepted
            );
        }
        let mut next = at(0.02);
        next[4] += 0.35;
        assert_eq!(g.check(0.05, &next, true), SampleStatus::Accepted);
    }

    #[test]
    fn a_sample_held_over_many_ticks_is_not_a_frozen_sensor() {
        // One sample held over a 100-tick communication step: none of its ticks
        // is frozen. The same value presented afresh at 20 more communication
        // points is a stuck sensor.
        let set = MeasurementSettings::default();
        let mut g = MeasurementGuard::new(set.clone()).unwrap();
        let x = at(0.3);
        assert_eq!(g.check(0.0, &x, true), SampleStatus::Accepted);
        for k in 1..100 {
            assert_eq!(
                g.check_held(k as f64 * 0.01, &x, true),
                SampleStatus::Accepted
            );
        }
        assert_eq!(g.stats().frozen, 0);
        let mut last = SampleStatus::Accepted;
        for k in 0..set.frozen_after {
            last = g.check(1.0 + k as f64 * 0.01, &x, true);
        }
        assert_eq!(last, SampleStatus::Frozen);
        assert_eq!(g.stats().frozen, 1);
        // A held tick is still judged: non-finite is lost, a new value is gated.
        assert_eq!(g.check_held(1.3, &at(f64::NAN), true), SampleStatus::Lost);
        assert_eq!(g.check_held(1.3, &at(50.0), true), SampleStatus::Rejected);
    }

    #[test]
    fn a_persistent_jump_is_reacquired_and_scattered_outliers_are_not() {
        let set = MeasurementSettings::default();
        let n = set.reacquire_after;
        let mut g = MeasurementGuard::new(set.clone()).unwrap();
        let mut t = 0.0;
        assert_eq!(g.check(t, &at(0.0), true), SampleStatus::Accepted);
        // Outliers alternating between +10 m and -10 m never agree with each other.
        for k in 0..3 * n {
            t += 0.01;
            let x = if k % 2 == 0 { 10.0 } else { -10.0 };
            assert_eq!(g.check(t, &at(x), true), SampleStatus::Rejected);
        }
        // A 5 m jump that persists (and moves on at 0.5 m/s) is taken after n samples
        // (the gate allows 4 m/s x 0.8 s + 0.1 m = 3.3 m by then).
        let mut verdicts = Vec::new();
        for k in 0..n {
            t += 0.01;
            verdicts.push(g.check(t, &at(5.0 + 0.005 * k as f64), true));
        }
        assert!(verdicts[..n - 1]
            .iter()
            .all(|v| *v == SampleStatus::Rejected));
        assert_eq!(verdicts[n - 1], SampleStatus::Reacquired);
        t += 0.01;
        assert_eq!(
            g.check(t, &at(5.0 + 0.005 * n as f64), true),
            SampleStatus::Accepted
        );
        assert_eq!(g.stats().rejected as usize, 3 * n + n - 1);
        assert_eq!(g.stats().reacquired, 1);
    }

    #[test]
    fn frozen_and_non_finite_samples_are_flagged() {
        let set = MeasurementSettings::default();
        let n = set.frozen_after;
        let mut g = MeasurementGuard::new(set).unwrap();
        for k in 1..=n {
            assert!(g.check(k as f64 * 0.01, &at(0.1), true).accepted());
        }
        assert_eq!(g.check(0.5, &at(0.1), true), SampleStatus::Frozen);
        assert_eq!(g.outage(), 1);
        assert_eq!(g.check(0.51, &at(0.11), true), SampleStatus::Accepted);
        let mut nan = at(0.0);
        nan[2] = f64::NAN;
        assert_eq!(g.check(0.52, &nan, true), SampleStatus::Lost);
        assert_eq!(g.check(0.53, &at(0.12), false), SampleStatus::Lost);
        assert_eq!(
            *g.stats(),
            GuardStats {
                lost: 2,
                frozen: 1,
                ..Default::default()
            }
        );
    }

    #[test]
    fn dead_reckoning_is_bounded() {
        let set = MeasurementSettings {
            max_dead_reckoning: 3,
            ..Default::default()
        };
        let mut g = MeasurementGuard::new(set).unwrap();
        let nan = State::from_element(f64::NAN);
        let mut used = Vec::new();
        for k in 0..5 {
            g.check(k as f64 * 0.01, &nan, true);
            used.push(g.dead_reckon());
        }
        assert_eq!(used, [true, true, true, false, false]);
    }

    #[test]
    fn solver_fault_schedule() {
        let mut f = SolverFaults::new(InjectedFault::Infeasible, 2, 3);
        let fails: Vec<bool> = (0..9).map(|_| f.take().is_some()).collect();
        assert_eq!(
            fails,
            [true, true, true, false, false, true, false, false, true]
        );
        assert_eq!(SolverFaults::default().take(), None);
    }
}
