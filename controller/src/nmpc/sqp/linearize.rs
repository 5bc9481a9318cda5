//! The QP's data at a guess: the linearisation of the dynamics along it, and
//! the adjoint iteration's corrected gradient where the Jacobians are kept.

use super::{Nmpc, QpBackend};
use crate::frames::state_difference;
use crate::model::State;
use crate::thrusters::Wrench;

impl Nmpc {
    pub(super) fn linearize(&mut self) {
        let n = self.settings.horizon;
        let zero = Wrench::zeros();
        for k in 0..n {
            let (f, a, b) =
                self.model
                    .rk4_with_jacobians(&self.xs[k], &self.us[k], &zero, self.settings.dt);
            self.a[k] = a;
            self.b[k] = b;
            self.defects[k] = f - self.xs[k + 1];
        }
        self.update_errors();
    }

    /// The wrapped tracking errors `X_d,k - X_k` at the guess.
    fn update_errors(&mut self) {
        for (e, (r, x)) in self.errors.iter_mut().zip(self.refs.iter().zip(&self.xs)) {
            *e = state_difference(r, x);
        }
    }

    /// Whether the next iteration may keep the Jacobians (see
    /// [`NmpcSettings::adjoint_iterations_min_horizon`]): the guess is a rollout (the line
    /// search's, so its defects are zero), and the Riccati solver's last QP
    /// ended on a set holding thrust bounds alone, whose factorisation it
    /// keeps. A held state row would see the kept Jacobians in its own
    /// gradient, which the correction below does not reach.
    pub(super) fn adjoint_iteration_applies(&self) -> bool {
        let held_thrusts_only = match &self.qp {
            QpBackend::Riccati { riccati, .. } => riccati.solved_on_thrust_bounds(),
            QpBackend::Clarabel(_) => false,
        };
        self.settings.adjoint_iterations() && self.settings.line_search && held_thrusts_only
    }

    /// The part of [`Nmpc::linearize`] that an adjoint iteration needs: the
    /// tracking errors, and the defects, zero on a rollout.
    pub(super) fn refresh_errors(&mut self) {
        self.update_errors();
        self.defects.iter_mut().for_each(|d| *d = State::zeros());
    }

    /// The adjoint iteration's gradient. With the kept `a`, `b` the QP's reduced
    /// gradient at a zero step is `r_k + B_k' mu_{k+1}`, its costates swept
    /// back through the kept Jacobians (`mu_N = q_N`, `mu_k = q_k + A_k' mu_{k+1}`;
    /// zero defects and `dx_0` make every state step zero there). The NLP's is
    /// the same with the Jacobians at the guess, swept by [`Uuv::rk4_vjp`]. The
    /// difference is added to `r_lin`, so a zero step solves the QP exactly
    /// where the guess solves the NLP.
    pub(super) fn correct_gradient(&mut self) {
        let n = self.settings.horizon;
        let (dt, zero) = (self.settings.dt, Wrench::zeros());
        let mut exact = self.data.q_lin[n];
        let mut kept = exact;
        for k in (0..n).rev() {
            let (ax, bu) = self
                .model
                .rk4_vjp(&self.xs[k], &self.us[k], &zero, dt, &exact);
            self.data.r_lin[k] += bu - self.b[k].tr_mul(&kept);
            exact = self.data.q_lin[k] + ax;
            kept = self.data.q_lin[k] + self.a[k].tr_mul(&kept);
        }
    }
}
