//! A serde snapshot of a [`DockingController`]'s run-time memory, so that a host
//! (the FMU's get/set/serialize FMU state) can save a controller and resume it
//! bit for bit.
//!
//! What is in it: everything a tick changes — the feedback channel (quantizer
//! memory and counters), the event trigger, the NMPC's plan buffers, the last
//! command, the tick counter and the statistics. What is not: the parts fixed at
//! construction (settings, model, the planned reference, the Clarabel solver).
//! Those are rebuilt by [`DockingController::new`] from the same settings, UUV
//! state and dock motion: planning is deterministic, and the QP is set up on a
//! canonical linearisation, so a fresh controller with the snapshot restored
//! computes exactly what the original would have. [`DockingController::restore`]
//! checks that the snapshot fits the controller it is restored into: the parts
//! the settings fix equal to its own, and the memory one its runs reach (levels
//! of its quantizer ladders, finite states, counters within the ticks run).

use super::{ControllerKind, ControllerStats, DockingController};
use crate::error::{self, ConfigError};
use crate::faults::MeasurementGuard;
use crate::feedback::Feedback;
use crate::link::MAX_TICKS;
use crate::model::State;
use crate::nmpc::PlanBuffers;
use crate::thrusters::Thrust;
use crate::trigger::EventTrigger;
use serde::{Deserialize, Serialize};

/// The run-time memory of a [`DockingController`] (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerSnapshot {
    kind: ControllerKind,
    /// Snap cost per DOF and reference at t = 0 of the plan it ran on: restoring
    /// into a controller with another plan is refused.
    plan_check: [f64; 12],
    feedback: Feedback,
    trigger: EventTrigger,
    nmpc: PlanBuffers,
    u_prev: Thrust,
    tick: u64,
    stats: ControllerStats,
    local_reads: u64,
    /// Measurement guard memory and the state used last tick (dead reckoning).
    guard: MeasurementGuard,
    x_used: State,
}

impl DockingController {
    fn plan_check(&self) -> [f64; 12] {
        let snap = self.plan.snap_cost_per_dof();
        let x0 = self.plan.reference(0.0);
        std::array::from_fn(|i| if i < 4 { snap[i] } else { x0[i - 4] })
    }

    /// Whether the memory in `s` is one a run of this controller reaches (the plan
    /// is checked by its import): every part built like this controller's, finite
    /// where a run keeps finite numbers, and every counter within the ticks run,
    /// so that a forged state (the FMU's checksum catches only corruption) gives
    /// outputs a run gives and no counter near overflow. The error names the field.
    fn check_memory(&self, s: &ControllerSnapshot) -> Result<(), ConfigError> {
        let ticks = s.tick;
        if ticks > MAX_TICKS {
            return Err(ConfigError::new(
                "snapshot.tick",
                format!("is {ticks}, more than 2^53"),
            ));
        }
        self.feedback
            .check_restorable(&s.feedback, ticks)
            .map_err(|e| e.within("snapshot.feedback"))?;
        self.trigger
            .check_restorable(&s.trigger, ticks)
            .map_err(|e| e.within("snapshot.trigger"))?;
        self.guard
            .check_restorable(&s.guard, ticks)
            .map_err(|e| e.within("snapshot.measurement"))?;
        let st = &s.stats;
        let time_ok = |us: f64| us.is_finite() && us >= 0.0;
        let max_iter = self.nmpc.settings().max_iter as u64;
        error::first_broken(
            [
                ("snapshot.u_prev", error::all_finite(s.u_prev.as_slice())),
                ("snapshot.x_used", error::all_finite(s.x_used.as_slice())),
                ("snapshot.local_reads", s.local_reads <= ticks),
                ("snapshot.stats.solves", st.solves <= ticks),
                ("snapshot.stats.local_ticks", st.local_ticks <= ticks),
                (
                    "snapshot.stats.solver_failures",
                    [
                        st.solver_failures,
                        st.terminal_slack_active,
                        st.law_warm_starts,
                    ]
                    .iter()
                    .all(|&n| n <= st.solves),
                ),
                (
                    "snapshot.stats.sqp_iterations",
                    st.sqp_iterations <= st.solves.saturating_mul(max_iter)
                        && st.adjoint_iterations <= st.sqp_iterations,
                ),
                (
                    "snapshot.stats.solve_time_us",
                    time_ok(st.solve_time_total_us)
                        && time_ok(st.solve_time_max_us)
                        && st.solve_time_us.iter().all(|&us| time_ok(us))
                        && st.solve_time_us.len() as u64 <= st.solves
                        && st.triggers.len() as u64 <= st.solves,
                ),
                (
                    "snapshot.stats.measurement",
                    st.measurement == *s.guard.stats(),
                ),
            ],
            &format!("is no state of this controller after {ticks} ticks"),
        )
    }

    /// The controller's run-time memory (see [`ControllerSnapshot`]).
    pub fn snapshot(&self) -> ControllerSnapshot {
        ControllerSnapshot {
            kind: self.kind,
            plan_check: self.plan_check(),
            feedback: self.feedback.clone(),
            trigger: self.trigger.clone(),
            nmpc: self.nmpc.export_plan(),
            u_prev: self.u_prev,
            tick: self.tick,
            stats: self.stats.clone(),
            local_reads: self.local_reads,
            guard: self.guard.clone(),
            x_used: self.x_used,
        }
    }

    /// Resume from a snapshot taken of a controller built with the same kind,
    /// settings, initial UUV state and dock motion. Refuses (and changes nothing)
    /// if the snapshot does not fit; the error names what differs.
    pub fn restore(&mut self, s: &ControllerSnapshot) -> Result<(), ConfigError> {
        if s.kind != self.kind {
            return Err(ConfigError::new(
                "snapshot.kind",
                format!(
                    "snapshot of a `{}` controller, this one is `{}`",
                    s.kind.as_str(),
                    self.kind.as_str()
                ),
            ));
        }
        if !error::same_bits(&s.plan_check, &self.plan_check()) {
            return Err(ConfigError::new(
                "snapshot.plan",
                "snapshot was taken on another docking reference (other initial state, dock motion or planner settings)",
            ));
        }
        self.check_memory(s)?;
        // The only fallible import last, so that a refusal changes nothing.
        self.nmpc
            .import_plan(&s.nmpc)
            .map_err(|e| e.within("snapshot.nmpc"))?;
        self.feedback = s.feedback.clone();
        self.trigger = s.trigger.clone();
        self.u_prev = s.u_prev;
        self.tick = s.tick;
        self.stats = s.stats.clone();
        self.local_reads = s.local_reads;
        self.guard = s.guard.clone();
        self.x_used = s.x_used;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::State;
    use crate::scenario::Scenario;

    /// Runs `ticks` ticks of the scenario's closed loop from tick `k0` and plant
    /// state `x`; returns the thrust bits of every tick and the final state.
    fn run(
        s: &Scenario,
        c: &mut DockingController,
        k0: usize,
        ticks: usize,
        mut x: State,
    ) -> (Vec<u64>, State) {
        let plant = s.controller.uuv().unwrap();
        let dt = s.dt();
        let mut bits = Vec::new();
        for k in k0..k0 + ticks {
            let t = k as f64 * dt;
            let out = c.step(t, &x, &s.dock_state(t));
            bits.extend(out.thrust.iter().chain(out.x_q.iter()).map(|v| v.to_bits()));
            bits.push(out.triggered() as u64);
            x = plant.rk4(&x, &out.thrust, &s.disturbance(&x), dt);
        }
        (bits, x)
    }

    fn fresh(s: &Scenario, kind: ControllerKind) -> DockingController {
        DockingController::new(kind, &s.controller, &State::from(s.uuv0), &s.dock).unwrap()
    }

    #[test]
    fn restored_controller_continues_bit_for_bit() {
        let s = Scenario::case(2).unwrap();
        for kind in ControllerKind::ALL {
            let mut a = fresh(&s, kind);
            let (_, x) = run(&s, &mut a, 0, 120, State::from(s.uuv0));
            // Through JSON, as the FMU stores it.
            let json = serde_json::to_string(&a.snapshot()).unwrap();
            let snap: ControllerSnapshot = serde_json::from_str(&json).unwrap();
            assert_eq!(snap, a.snapshot());
            // Restored into a fresh controller, and into one with another history
            // (its QP solved other problems before): both continue as `a` does.
            let mut b = fresh(&s, kind);
            b.restore(&snap).unwrap();
            let mut c = fresh(&s, kind);
            let mut x_other = x;
            x_other[0] += 0.3;
            run(&s, &mut c, 0, 37, x_other);
            c.restore(&snap).unwrap();
            let (ra, xa) = run(&s, &mut a, 120, 150, x);
            let (rb, xb) = run(&s, &mut b, 120, 150, x);
            let (rc, xc) = run(&s, &mut c, 120, 150, x);
            assert!(
                ra == rb && ra == rc,
                "{kind:?}: outputs differ after restore"
            );
            assert_eq!(xa, xb);
            assert_eq!(xa, xc);
            // Everything but the wall-clock solve times (never in an output).
            let counts = |c: &DockingController| {
                let st = c.stats();
                (
                    st.solves,
                    st.solver_failures,
                    st.local_ticks,
                    st.sqp_iterations,
                    st.adjoint_iterations,
                )
            };
            assert_eq!(counts(&a), counts(&b));
            assert_eq!(a.stats().triggers, b.stats().triggers);
            assert_eq!(a.stats().solve_time_us.len(), b.stats().solve_time_us.len());
            assert_eq!(a.transmissions(), c.transmissions());
            if kind != ControllerKind::Bsc {
                assert!(a.stats().solves > 10, "{kind:?} solved");
            }
        }
    }

    #[test]
    fn adjoint_iterations_are_counted_and_restored() {
        // At N = 100 the adjoint iterations are on (from N = 10 by default).
        let mut s = Scenario::case(1).unwrap();
        s.controller.nmpc.horizon = 100;
        let mut a = fresh(&s, ControllerKind::Mpc);
        let (_, x) = run(&s, &mut a, 0, 250, State::from(s.uuv0));
        let st = a.stats();
        // Counted from each solve's SolveInfo (measured: 119 of 620 SQP
        // iterations in 250 solves); a solve's first iteration is never an
        // adjoint one (they start from the third), so the sum stays below
        // the SQP iterations less one per solve.
        assert!(st.adjoint_iterations >= 50, "{st:?}");
        assert!(st.adjoint_iterations + st.solves <= st.sqp_iterations);
        let snap: ControllerSnapshot =
            serde_json::from_str(&serde_json::to_string(&a.snapshot()).unwrap()).unwrap();
        let mut b = fresh(&s, ControllerKind::Mpc);
        b.restore(&snap).unwrap();
        assert_eq!(b.stats().adjoint_iterations, st.adjoint_iterations);
        let (ra, _) = run(&s, &mut a, 250, 10, x);
        let (rb, _) = run(&s, &mut b, 250, 10, x);
        assert!(ra == rb);
        assert_eq!(a.stats().adjoint_iterations, b.stats().adjoint_iterations);
    }

    #[test]
    fn without_history_the_outputs_and_counters_are_the_same_and_nothing_grows() {
        let s = Scenario::case(2).unwrap();
        let mut a = fresh(&s, ControllerKind::Etqmpc);
        let mut b = fresh(&s, ControllerKind::Etqmpc);
        b.set_history(false);
        let (ra, _) = run(&s, &mut a, 0, 300, State::from(s.uuv0));
        let (rb, _) = run(&s, &mut b, 0, 300, State::from(s.uuv0));
        assert!(ra == rb, "outputs differ without history");
        let (sa, sb) = (a.stats(), b.stats());
        assert!(sa.solves > 10);
        assert_eq!(
            (sa.solves, sa.sqp_iterations),
            (sb.solves, sb.sqp_iterations)
        );
        assert_eq!(sa.triggers.len() as u64, sa.solves);
        assert_eq!(sa.solve_time_us.len() as u64, sa.solves);
        assert!(sb.triggers.is_empty() && sb.solve_time_us.is_empty());
        // The streaming figures are kept with or without history, and are exact.
        let total: f64 = sa.solve_time_us.iter().sum();
        assert!((sa.solve_time_total_us - total).abs() <= 1e-9 * total.max(1.0));
        assert_eq!(
            sa.solve_time_max_us,
            sa.solve_time_us.iter().cloned().fold(0.0, f64::max)
        );
        assert!(sb.solve_time_total_us > 0.0 && sb.solve_time_max_us > 0.0);
    }

    #[test]
    fn a_snapshot_that_does_not_fit_is_refused_and_changes_nothing() {
        let s = Scenario::case(1).unwrap();
        let mut a = fresh(&s, ControllerKind::Etqmpc);
        run(&s, &mut a, 0, 20, State::from(s.uuv0));
        let snap = a.snapshot();

        let mut mpc = fresh(&s, ControllerKind::Mpc);
        let err = mpc.restore(&snap).unwrap_err();
        assert_eq!(err.field, "snapshot.kind");

        let mut other = s.clone();
        other.controller.nmpc.horizon = 8;
        let mut b = fresh(&other, ControllerKind::Etqmpc);
        let before = b.snapshot();
        let err = b.restore(&snap).unwrap_err();
        assert_eq!(err.field, "snapshot.nmpc.horizon");
        assert_eq!(b.snapshot(), before);

        let mut other = s.clone();
        other.dock.pose0[0] += 1.0;
        let err = fresh(&other, ControllerKind::Etqmpc)
            .restore(&snap)
            .unwrap_err();
        assert_eq!(err.field, "snapshot.plan");

        let mut other = s.clone();
        other.controller.trigger.sigma *= 2.0;
        let err = fresh(&other, ControllerKind::Etqmpc)
            .restore(&snap)
            .unwrap_err();
        assert_eq!(err.field, "snapshot.trigger.settings");
    }

    /// Memory no run produces, in a snapshot of the right controller (a forged
    /// state: the FMU's checksum catches only corruption), is refused with the
    /// field named, and the controller is unchanged.
    #[test]
    fn forged_memory_is_refused_and_changes_nothing() {
        let s = Scenario::case(1).unwrap();
        let mut a = fresh(&s, ControllerKind::Etqmpc);
        run(&s, &mut a, 0, 60, State::from(s.uuv0));
        let good = serde_json::to_value(a.snapshot()).unwrap();
        type Edit<'a> = &'a dyn Fn(&mut serde_json::Value);
        let cases: [(&str, Edit); 13] = [
            ("snapshot.tick", &|v| v["tick"] = (1u64 << 60).into()),
            ("snapshot.feedback.lost", &|v| {
                v["feedback"]["lost"] = 61.into()
            }),
            ("snapshot.feedback.quantizer.channels[2].value", &|v| {
                v["feedback"]["quantizer"]["channels"][2]["value"] = 0.123.into()
            }),
            ("snapshot.feedback.quantizer.channels[0].out", &|v| {
                v["feedback"]["quantizer"]["channels"][0]["out"]["index"] = 1_000_000_000.into()
            }),
            ("snapshot.feedback.quantizer.channels[1].ladder", &|v| {
                v["feedback"]["quantizer"]["channels"][1]["ladder"]["g"] = 2.0.into()
            }),
            ("snapshot.feedback.quantizer.channels[3].prev", &|v| {
                v["feedback"]["quantizer"]["channels"][3]["prev"] = 1e9.into()
            }),
            ("snapshot.feedback.quantizer.stats.samples", &|v| {
                v["feedback"]["quantizer"]["stats"]["samples"] = u64::MAX.into()
            }),
            ("snapshot.trigger.elapsed", &|v| {
                v["trigger"]["elapsed"] = 61.into()
            }),
            ("snapshot.trigger.weights", &|v| {
                v["trigger"]["weights"][0] = 2.5.into()
            }),
            ("snapshot.measurement.outage", &|v| {
                v["guard"]["outage"] = 1000.into()
            }),
            ("snapshot.stats.solves", &|v| {
                v["stats"]["solves"] = 61.into()
            }),
            ("snapshot.stats.sqp_iterations", &|v| {
                v["stats"]["sqp_iterations"] = 1_000_000.into()
            }),
            ("snapshot.stats.measurement", &|v| {
                v["stats"]["measurement"]["lost"] = 3.into()
            }),
        ];
        let mut b = fresh(&s, ControllerKind::Etqmpc);
        let before = b.snapshot();
        for (field, edit) in cases {
            let mut v = good.clone();
            edit(&mut v);
            let forged: ControllerSnapshot = serde_json::from_value(v).unwrap();
            let err = b.restore(&forged).unwrap_err();
            assert_eq!(err.field, field, "{err}");
            assert_eq!(b.snapshot(), before, "{field}");
        }
        // Non-finite numbers, which JSON cannot carry.
        let mut forged: ControllerSnapshot = serde_json::from_value(good).unwrap();
        forged.x_used[4] = f64::NAN;
        assert_eq!(b.restore(&forged).unwrap_err().field, "snapshot.x_used");
        forged.x_used = a.snapshot().x_used;
        forged.u_prev[0] = f64::INFINITY;
        assert_eq!(b.restore(&forged).unwrap_err().field, "snapshot.u_prev");
        assert_eq!(b.snapshot(), before);
        b.restore(&a.snapshot()).unwrap();
    }

    /// The other side of the checks above: every snapshot a run passes through
    /// fits (each law; quantized in each frame and exact feedback; with a
    /// measurement guard that rejects and dead-reckons, and non-finite samples).
    #[test]
    fn every_snapshot_of_a_run_passes_the_memory_checks() {
        use crate::feedback::QuantFrame;
        for (case, kind, frame, quantize, horizon) in [
            (1, ControllerKind::Etqmpc, QuantFrame::Absolute, true, 5),
            (2, ControllerKind::Etqmpc, QuantFrame::DockRelative, true, 5),
            (1, ControllerKind::Etqmpc, QuantFrame::Error, true, 5),
            (2, ControllerKind::Mpc, QuantFrame::Absolute, false, 5),
            (1, ControllerKind::Bsc, QuantFrame::Absolute, true, 5),
            // Law warm starts (ETQMPC) and adjoint iterations are on from N = 10.
            (1, ControllerKind::Etqmpc, QuantFrame::Absolute, false, 20),
            (1, ControllerKind::Mpc, QuantFrame::Absolute, true, 20),
        ] {
            let mut s = Scenario::case(case).unwrap();
            s.controller.nmpc.horizon = horizon;
            s.controller.feedback.frame = frame;
            s.controller.feedback.quantize = quantize;
            s.controller.measurement.gate = true;
            s.controller.measurement.dead_reckoning = true;
            let mut c = fresh(&s, kind);
            let reference = fresh(&s, kind);
            let plant = s.controller.uuv().unwrap();
            let mut x = State::from(s.uuv0);
            for k in 0..400usize {
                let t = k as f64 * s.dt();
                let mut x_meas = x;
                match k % 50 {
                    7 => x_meas[2] = f64::NAN,
                    // An implausible jump, rejected by the gate.
                    20 => x_meas[0] += 5.0,
                    _ => {}
                }
                let out = c.step(t, &x_meas, &s.dock_state(t));
                x = plant.rk4(&x, &out.thrust, &s.disturbance(&x), s.dt());
                let checked = reference.check_memory(&c.snapshot());
                assert!(
                    checked.is_ok(),
                    "case {case} {kind:?} {frame:?} tick {k}: {checked:?}"
                );
            }
            let st = c.stats();
            let m = &st.measurement;
            assert!(m.lost > 0 && m.rejected > 0 && m.dead_reckoned > 0, "{m:?}");
            match (kind, horizon) {
                (ControllerKind::Etqmpc, 20) => assert!(st.law_warm_starts > 0, "{st:?}"),
                (ControllerKind::Mpc, 20) => assert!(st.adjoint_iterations > 0, "{st:?}"),
                _ => {}
            }
        }
    }
}
