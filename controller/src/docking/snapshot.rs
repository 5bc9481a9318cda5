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
//! checks that the snapshot fits the controller it is restored into.

use super::{ControllerKind, ControllerStats, DockingController};
use crate::error::ConfigError;
use crate::faults::MeasurementGuard;
use crate::feedback::Feedback;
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
        let same_bits =
            |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        if !same_bits(&s.plan_check, &self.plan_check()) {
            return Err(ConfigError::new(
                "snapshot.plan",
                "snapshot was taken on another docking reference (other initial state, dock motion or planner settings)",
            ));
        }
        if s.feedback.settings() != self.feedback.settings() {
            return Err(ConfigError::new(
                "snapshot.feedback",
                "feedback settings differ from this controller's",
            ));
        }
        if s.trigger.settings() != self.trigger.settings() {
            return Err(ConfigError::new(
                "snapshot.trigger",
                "trigger settings differ from this controller's",
            ));
        }
        if s.guard.settings() != self.guard.settings() {
            return Err(ConfigError::new(
                "snapshot.measurement",
                "measurement guard settings differ from this controller's",
            ));
        }
        if !s.u_prev.iter().all(|v| v.is_finite()) {
            return Err(ConfigError::new(
                "snapshot.u_prev",
                "non-finite last command",
            ));
        }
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
        assert_eq!(err.field, "snapshot.trigger");
    }
}
