//! The docking controllers composed from their parts: the feedback channel
//! (quantizer), the reference, and one of the control laws of SPEC §8 —
//! `etqmpc` (NMPC + event trigger + dual-mode local law), `mpc` (the same NMPC
//! solved every tick) and `bsc` (backstepping). The scenario runner and the FMU
//! both drive this one type, tick by tick.

use crate::bsc::{Bsc, BscSettings};
use crate::error::{ConfigError, Error};
use crate::faults::{
    GuardStats, MeasurementGuard, MeasurementSettings, SampleStatus, SolverFaults,
};
use crate::feedback::{DockState, Feedback, FeedbackSettings};
use crate::frames::state_difference;
use crate::local_law::{LocalLaw, LocalLawSettings};
use crate::model::{ModelParams, State, Uuv};
use crate::nmpc::{Nmpc, NmpcSettings, SolveInfo};
use crate::planner::{DockMotion, DockingPlan, PlannerSettings};
use crate::thrusters::{Thrust, ThrusterParams, Thrusters, Wrench};
use crate::trigger::{EventTrigger, TriggerCause, TriggerSettings};
use serde::{Deserialize, Serialize};
use std::time::Instant;

mod snapshot;
pub use snapshot::ControllerSnapshot;

/// Which control law runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Event-triggered quantized NMPC (the proposed method).
    Etqmpc,
    /// Periodic NMPC: a solve at every tick.
    Mpc,
    /// Backstepping (Fossen), allocated per SPEC §3.
    Bsc,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 3] = [
        ControllerKind::Etqmpc,
        ControllerKind::Mpc,
        ControllerKind::Bsc,
    ];

    pub fn as_str(&self) -> &'static str {
        match self {
            ControllerKind::Etqmpc => "etqmpc",
            ControllerKind::Mpc => "mpc",
            ControllerKind::Bsc => "bsc",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.as_str() == s)
    }

    /// Integer code of the FMU parameter `controller`.
    pub fn from_code(code: i64) -> Option<Self> {
        match code {
            0 => Some(ControllerKind::Etqmpc),
            1 => Some(ControllerKind::Mpc),
            2 => Some(ControllerKind::Bsc),
            _ => None,
        }
    }
}

/// Every setting of a controller, one section per component (defaults: the paper's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSettings {
    pub model: ModelParams,
    pub thrusters: ThrusterParams,
    pub planner: PlannerSettings,
    pub nmpc: NmpcSettings,
    pub trigger: TriggerSettings,
    pub feedback: FeedbackSettings,
    pub local_law: LocalLawSettings,
    pub bsc: BscSettings,
    /// Measurement guard: plausibility gate, frozen-sensor check, dead reckoning.
    pub measurement: MeasurementSettings,
}

/// The longest horizon at which ETQMPC with `nmpc.rti` was measured to track as
/// with the converged SQP (Case I and II, 16 perturbed starts each:
/// docs/performance.md); beyond it [`ControllerSettings::caveats`] warns.
pub const RTI_EVENT_TRIGGER_MAX_HORIZON: usize = 20;

impl ControllerSettings {
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.model.validate().map_err(|e| e.within("model"))?;
        self.thrusters
            .validate()
            .map_err(|e| e.within("thrusters"))?;
        self.planner.validate().map_err(|e| e.within("planner"))?;
        self.nmpc.validate().map_err(|e| e.within("nmpc"))?;
        self.trigger.validate().map_err(|e| e.within("trigger"))?;
        self.feedback.validate().map_err(|e| e.within("feedback"))?;
        self.local_law
            .validate()
            .map_err(|e| e.within("local_law"))?;
        self.bsc.validate().map_err(|e| e.within("bsc"))?;
        self.measurement
            .validate()
            .map_err(|e| e.within("measurement"))
    }

    /// Valid settings measured to work poorly for `kind`, each a message naming
    /// them: the FMU logs them as a warning at `fmi2ExitInitializationMode`, the
    /// CLI prints them before a run.
    pub fn caveats(&self, kind: ControllerKind) -> Vec<String> {
        caveats(&self.nmpc, kind)
    }

    /// The nominal model these settings describe.
    pub fn uuv(&self) -> Result<Uuv, ConfigError> {
        let thrusters =
            Thrusters::new(self.thrusters.clone()).map_err(|e| e.within("thrusters"))?;
        Uuv::new(self.model.clone(), thrusters).map_err(|e| e.within("model"))
    }
}

/// [`ControllerSettings::caveats`] of NMPC settings `n` for `kind`.
fn caveats(n: &NmpcSettings, kind: ControllerKind) -> Vec<String> {
    let mut out = Vec::new();
    if kind == ControllerKind::Etqmpc && n.rti && n.horizon > RTI_EVENT_TRIGGER_MAX_HORIZON {
        out.push(format!(
            "`nmpc.rti` with the event trigger at N = {}: it was measured to track as the \
             converged SQP only up to N = {RTI_EVENT_TRIGGER_MAX_HORIZON}, and from N = 50 up \
             Case I's position MSE is 1.5-900x the converged SQP's (an unconverged plan \
             predicts its own states, so no deviation triggers its re-solve)",
            n.horizon
        ));
    }
    out
}

/// What one tick produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput {
    /// Thruster command for the coming tick, always finite and within bounds.
    pub thrust: Thrust,
    /// `Theta * thrust`.
    pub tau: Wrench,
    /// Reference at this tick.
    pub x_d: State,
    /// The (quantized) state the law saw.
    pub x_q: State,
    /// A new NMPC solve was started at this tick, and why.
    pub cause: Option<TriggerCause>,
    /// The dual-mode local law produced the command.
    pub local_mode: bool,
    /// The solve of this tick failed and the SPEC §5 fallback was used.
    pub failed: bool,
    /// What the measurement guard made of this tick's sample.
    pub sample: SampleStatus,
}

impl TickOutput {
    pub fn triggered(&self) -> bool {
        self.cause.is_some()
    }
}

/// Counters since construction.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerStats {
    /// NMPC solves started (successful or not).
    pub solves: u64,
    /// Solves that failed (QP status or non-finite numbers) and fell back.
    pub solver_failures: u64,
    /// Ticks run by the local law.
    pub local_ticks: u64,
    /// Solves whose terminal-set slack was active (> 1e-9).
    pub terminal_slack_active: u64,
    /// SQP iterations summed over solves.
    pub sqp_iterations: u64,
    /// Of those, the adjoint ones (kept Jacobians, corrected gradient;
    /// [`crate::nmpc::NmpcSettings::adjoint_iterations_min_horizon`]).
    #[serde(default)]
    pub adjoint_iterations: u64,
    /// Solves started from the local law's rollout, where the plan had run
    /// out and that rollout cost less than the held last thrust
    /// ([`crate::nmpc::Nmpc::solve_from_law`]).
    #[serde(default)]
    pub law_warm_starts: u64,
    /// Wall time of all solves together, microseconds (always kept; never affects
    /// outputs).
    pub solve_time_total_us: f64,
    /// Longest single solve, microseconds (always kept).
    pub solve_time_max_us: f64,
    /// Wall time of each solve, microseconds (for the report; never affects outputs).
    /// Per-solve history: recorded only while [`DockingController::set_history`] is
    /// on (the default), so that a long-running host can keep memory constant.
    pub solve_time_us: Vec<f64>,
    /// Tick indices at which a solve started, with their cause (history, as
    /// `solve_time_us`).
    pub triggers: Vec<(u64, TriggerCause)>,
    /// Measurement-guard counters (lost, frozen, rejected, re-acquired, dead-reckoned).
    pub measurement: GuardStats,
}

/// A docking controller: feedback, reference and one control law.
pub struct DockingController {
    kind: ControllerKind,
    uuv: Uuv,
    plan: DockingPlan,
    feedback: Feedback,
    nmpc: Nmpc,
    trigger: EventTrigger,
    local: LocalLaw,
    bsc: Bsc,
    u_prev: Thrust,
    tick: u64,
    stats: ControllerStats,
    /// Local-law reads of the full state (counted as transmissions, SPEC §5).
    local_reads: u64,
    guard: MeasurementGuard,
    /// The state the law used at the previous tick (dead reckoning starts from it).
    x_used: State,
    solver_faults: SolverFaults,
    /// Record the per-solve history in `stats` (see [`DockingController::set_history`]).
    history: bool,
}

impl DockingController {
    /// Validate the settings and plan the docking reference from the UUV's
    /// initial state and the dock's motion.
    pub fn new(
        kind: ControllerKind,
        settings: &ControllerSettings,
        uuv0: &State,
        dock: &DockMotion,
    ) -> Result<Self, Error> {
        settings.validate()?;
        let uuv = settings.uuv()?;
        let plan = DockingPlan::plan(&settings.planner, uuv0, dock)?;
        let nmpc = Nmpc::new(settings.nmpc.clone(), uuv.clone()).map_err(|e| e.within("nmpc"))?;
        Ok(Self {
            kind,
            feedback: Feedback::new(settings.feedback.clone()).map_err(|e| e.within("feedback"))?,
            trigger: EventTrigger::new(settings.trigger.clone(), &settings.nmpc.p)
                .map_err(|e| e.within("trigger"))?,
            local: LocalLaw::new(settings.local_law.clone(), uuv.clone())
                .map_err(|e| e.within("local_law"))?,
            bsc: Bsc::new(settings.bsc.clone(), uuv.clone()).map_err(|e| e.within("bsc"))?,
            plan,
            nmpc,
            uuv,
            u_prev: Thrust::zeros(),
            tick: 0,
            stats: ControllerStats::default(),
            local_reads: 0,
            guard: MeasurementGuard::new(settings.measurement.clone())
                .map_err(|e| e.within("measurement"))?,
            x_used: *uuv0,
            solver_faults: SolverFaults::default(),
            history: true,
        })
    }

    /// Keep (`true`, the default) or stop keeping the per-solve history
    /// (`ControllerStats::solve_time_us`, `triggers`), which grows by one entry per
    /// solve. Counters and the solve-time total and maximum are kept either way.
    /// The scenario runner keeps it for its metrics; the FMU turns it off so that
    /// its memory stays flat over runs of any length (issue #7 soak). Turning it
    /// off leaves what was recorded so far in place.
    pub fn set_history(&mut self, on: bool) {
        self.history = on;
    }

    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    pub fn plan(&self) -> &DockingPlan {
        &self.plan
    }

    pub fn stats(&self) -> &ControllerStats {
        &self.stats
    }

    pub fn feedback(&self) -> &Feedback {
        &self.feedback
    }

    /// Ticks run so far (calls of [`Self::step`] and [`Self::step_held`]).
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// [`ControllerSettings::caveats`] of the settings this controller runs.
    pub fn caveats(&self) -> Vec<String> {
        caveats(self.nmpc.settings(), self.kind)
    }

    /// Channel updates transmitted: quantized changes plus local-law full reads.
    pub fn transmissions(&self) -> u64 {
        self.feedback.quantizer_stats().transmissions + 8 * self.local_reads
    }

    /// Bits of those transmissions.
    pub fn transmitted_bits(&self) -> u64 {
        self.feedback.quantizer_stats().bits + self.local_reads * self.feedback.bits_per_state()
    }

    fn dt(&self) -> f64 {
        self.nmpc.settings().dt
    }

    /// Samples rejected by the plausibility gate so far (FMU output `rejectedSamples`).
    pub fn rejected_samples(&self) -> u64 {
        self.guard.stats().rejected
    }

    /// Make chosen future solves fail (tests of the SPEC §5 fallback; the NMPC
    /// itself is untouched): see [`SolverFaults`].
    #[cfg(any(test, feature = "fault-injection"))]
    pub fn inject_solver_faults(&mut self, faults: SolverFaults) {
        self.solver_faults = faults;
    }

    /// Pass the sample through the measurement guard to the feedback channel; a
    /// sample not accepted is replaced by the dead-reckoned or the held state.
    fn guarded_sample(
        &mut self,
        t: f64,
        x_meas: &State,
        dock: &DockState,
        x_d: &State,
        held: bool,
    ) -> (State, SampleStatus) {
        let status = if held {
            self.guard.check_held(t, x_meas, dock.is_finite())
        } else {
            self.guard.check(t, x_meas, dock.is_finite())
        };
        match status {
            SampleStatus::Accepted | SampleStatus::Reacquired => {
                return (self.feedback.sample(x_meas, dock, x_d), status)
            }
            // Counted as lost by the feedback channel, which holds.
            SampleStatus::Lost => self.feedback.sample(x_meas, dock, x_d),
            SampleStatus::Frozen | SampleStatus::Rejected => self.feedback.hold(),
        };
        let x = if self.guard.dead_reckon() {
            self.uuv
                .rk4(&self.x_used, &self.u_prev, &Wrench::zeros(), self.dt())
        } else {
            self.x_used
        };
        (x, status)
    }

    /// One control tick at time `t` with the measured state and the dock's state.
    pub fn step(&mut self, t: f64, x_meas: &State, dock: &DockState) -> TickOutput {
        self.tick(t, x_meas, dock, false)
    }

    /// [`Self::step`] for a later tick of the last tick's sample, which a master
    /// holds over a communication step of several ticks (an FMU's `doStep` with
    /// h = k Ts): the measurement guard does not take the repeats for a frozen
    /// sensor ([`MeasurementGuard::check_held`]).
    pub fn step_held(&mut self, t: f64, x_meas: &State, dock: &DockState) -> TickOutput {
        self.tick(t, x_meas, dock, true)
    }

    fn tick(&mut self, t: f64, x_meas: &State, dock: &DockState, held: bool) -> TickOutput {
        let x_d = self.plan.reference(t);
        let (x_q, sample) = self.guarded_sample(t, x_meas, dock, &x_d, held);
        self.x_used = x_q;
        self.stats.measurement = *self.guard.stats();
        let mut out = TickOutput {
            thrust: Thrust::zeros(),
            tau: Wrench::zeros(),
            x_d,
            x_q,
            cause: None,
            local_mode: false,
            failed: false,
            sample,
        };
        let thrust = match self.kind {
            ControllerKind::Bsc => {
                let xdot_d = self.plan.reference_derivative(t);
                self.bsc.command(&x_q, &x_d, &xdot_d).thrust
            }
            ControllerKind::Mpc => self.nmpc_tick(t, &x_q, Some(TriggerCause::Periodic), &mut out),
            ControllerKind::Etqmpc => {
                let e = state_difference(&x_d, &x_q);
                if self.nmpc.settings().terminal_value(&e) <= self.nmpc.settings().terminal_eps2 {
                    // Dual mode: inside Omega_eps the local law runs and the state
                    // is read every tick.
                    self.trigger.enter_local_mode();
                    self.stats.local_ticks += 1;
                    self.local_reads += 1;
                    out.local_mode = true;
                    self.local_thrust(&x_q, &x_d)
                } else {
                    let cause =
                        self.trigger
                            .check(&x_q, self.nmpc.predicted_states(), self.nmpc.horizon());
                    self.nmpc_tick(t, &x_q, cause, &mut out)
                }
            }
        };
        let thrust = self.sanitize(thrust);
        out.thrust = thrust;
        out.tau = self.uuv.thrusters().wrench(&thrust);
        self.u_prev = thrust;
        self.tick += 1;
        out
    }

    pub(crate) fn local_thrust(&self, x_q: &State, x_d: &State) -> Thrust {
        self.local.command(x_q, x_d).thrust
    }

    /// Solve if `cause` says so, then apply the plan's entry for this tick;
    /// on failure fall back to the shifted previous plan or the local law.
    fn nmpc_tick(
        &mut self,
        t: f64,
        x_q: &State,
        cause: Option<TriggerCause>,
        out: &mut TickOutput,
    ) -> Thrust {
        if let Some(cause) = cause {
            out.cause = Some(cause);
            self.stats.solves += 1;
            if self.history {
                self.stats.triggers.push((self.tick, cause));
            }
            let plan = &self.plan;
            self.nmpc.sample_references(t, |s| plan.reference(s));
            let shift = self.trigger.elapsed();
            let started = Instant::now();
            let result = match self.solver_faults.take() {
                Some(failure) => Err(failure),
                // Where the plan has run out, the local law's rollout is the
                // other guess (from `nmpc.law_warm_start_min_horizon` up).
                None => {
                    let local = &self.local;
                    self.nmpc
                        .solve_from_law(x_q, &self.u_prev, shift, |x, x_d| {
                            local.command(x, x_d).thrust
                        })
                }
            };
            let us = started.elapsed().as_secs_f64() * 1e6;
            self.stats.solve_time_total_us += us;
            self.stats.solve_time_max_us = self.stats.solve_time_max_us.max(us);
            if self.history {
                self.stats.solve_time_us.push(us);
            }
            match result {
                Ok(info) => self.record(&info),
                Err(_) => {
                    self.stats.solver_failures += 1;
                    out.failed = true;
                    if !self.nmpc.has_plan() || self.trigger.elapsed() >= self.nmpc.horizon() {
                        // No usable plan left: the local law holds the vehicle.
                        self.trigger.drop_plan();
                        out.local_mode = true;
                        return self.local_thrust(x_q, &out.x_d);
                    }
                    // Keep the shifted previous plan.
                    let u = self.nmpc.planned_thrust()[self.trigger.elapsed()];
                    self.trigger.advance();
                    return u;
                }
            }
        }
        let u = self.nmpc.planned_thrust()[self.trigger.elapsed()];
        self.trigger.advance();
        u
    }

    fn record(&mut self, info: &SolveInfo) {
        self.trigger.plan_made();
        self.stats.law_warm_starts += u64::from(info.law_guess);
        self.stats.sqp_iterations += info.iterations as u64;
        self.stats.adjoint_iterations += info.adjoint_iterations as u64;
        if info.terminal_slack > 1e-9 {
            self.stats.terminal_slack_active += 1;
        }
    }

    /// Last line of defence: nothing non-finite or out of bounds reaches a thruster.
    fn sanitize(&self, u: Thrust) -> Thrust {
        let umax = self.uuv.thrusters().u_max();
        if u.iter().all(|v| v.is_finite()) {
            u.map(|v| v.clamp(-umax, umax))
        } else {
            Thrust::zeros()
        }
    }
}
