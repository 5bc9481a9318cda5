//! Taking the QP's step: backtracking on rolled-out trials, priced by the
//! softened NLP's own objective.

use super::Nmpc;
use crate::frames::state_difference;
use crate::model::{State, Uuv};
use crate::thrusters::{Thrust, Wrench};

impl Nmpc {
    pub(super) fn apply_step(&mut self, alpha: f64) {
        for (x, d) in self.xs.iter_mut().zip(&self.step.dx) {
            *x += d * alpha;
        }
        for (u, d) in self.us.iter_mut().zip(&self.step.du) {
            *u += d * alpha;
        }
    }

    /// Backtracking on the thrust step with the states rolled out on the model,
    /// so every trial is dynamically feasible and is judged by the true objective.
    /// On the rolled-out guess the multiple-shooting QP equals the condensed
    /// single-shooting one, so the full step is the Gauss-Newton step and is
    /// accepted wherever the model is accurate; an l1 merit on the defects would
    /// reject it near the solution (the Maratos effect) and crawl. Falls back to
    /// the smallest step if no trial decreases the cost (the QP's own accuracy).
    /// Returns the cost of the step taken.
    pub(super) fn line_search(&mut self, x0: &State, u_prev: &Thrust, cost_before: f64) -> f64 {
        let u_max = self.model.thrusters().u_max();
        let (mut alpha, mut trial) = (1.0, f64::NAN);
        for attempt in 0..8 {
            for k in 0..self.us.len() {
                self.trial_us[k] =
                    (self.us[k] + self.step.du[k] * alpha).map(|v| v.clamp(-u_max, u_max));
            }
            rollout(
                &self.model,
                self.settings.dt,
                x0,
                &self.trial_us,
                &mut self.trial_xs,
            );
            trial = self.cost(&self.trial_xs, &self.trial_us, u_prev);
            if trial <= cost_before || attempt == 7 {
                break;
            }
            alpha *= 0.5;
        }
        self.us.copy_from_slice(&self.trial_us);
        self.xs.copy_from_slice(&self.trial_xs);
        trial
    }

    /// The objective of the softened NLP for a state/thrust sequence against the
    /// current references: tracking and thrust cost plus the exact penalties of the
    /// terminal-set and velocity-box violations (what the QP's slacks price).
    pub fn cost(&self, xs: &[State], us: &[Thrust], u_prev: &Thrust) -> f64 {
        let st = &self.settings;
        let n = st.horizon;
        let mut j = 0.0;
        for k in 0..n {
            let e = state_difference(&self.refs[k], &xs[k]);
            let du = us[k] - if k == 0 { u_prev } else { &us[k - 1] };
            for i in 0..8 {
                j += st.dt * st.q[i] * e[i] * e[i];
            }
            for i in 0..6 {
                j += st.dt * (st.r[i] * us[k][i] * us[k][i] + st.s[i] * du[i] * du[i]);
            }
        }
        // One slack per velocity row and stage (the QP's softening).
        for (k, x) in xs.iter().enumerate().skip(1) {
            for c in 0..4 {
                let ub = st.velocity_bounds[c] - st.tightening(k, 4 + c);
                let s = (x[4 + c].abs() - ub).max(0.0);
                j += st.box_slack_linear * s + st.box_slack_quadratic * s * s;
            }
        }
        let e = state_difference(&self.refs[n], &xs[n]);
        let v = st.terminal_value(&e);
        let s_term = (v.sqrt() - st.terminal_eps2.sqrt()).max(0.0);
        j + v + st.terminal_slack_linear * s_term + st.terminal_slack_quadratic * s_term * s_term
    }
}

/// `xs[0] = x0`, `xs[k+1] = F(xs[k], us[k])` on the nominal model (`xs` holds
/// `us.len() + 1` states): the trajectory every plan and guess is priced on.
pub fn rollout(model: &Uuv, dt: f64, x0: &State, us: &[Thrust], xs: &mut [State]) {
    xs[0] = *x0;
    for k in 0..us.len() {
        xs[k + 1] = model.rk4(&xs[k], &us[k], &Wrench::zeros(), dt);
    }
}
