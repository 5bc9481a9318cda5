//! Settings of the NMPC (SPEC §5), with the paper's values as defaults.

use crate::error::{self, ConfigError};
use serde::{Deserialize, Serialize};

/// Which solver the SQP uses for its QPs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum QpSolverKind {
    /// The structured interior-point method with a Riccati recursion (O(N) per
    /// iteration, allocation-free); falls back to Clarabel when it reports trouble.
    /// Needs `s = 0` (no input-rate weight).
    Riccati,
    /// Clarabel, the general conic solver (the reference).
    Clarabel,
}

/// NMPC problem and SQP solver settings. Weights and slack penalties lie in
/// `(0, 1e12]` (`[0, 1e12]` where 0 switches a term off), the velocity box in
/// `(0, 100]`, the tightening's `d` in `[0, 1e6]` and `H` in `(0, 1e6]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NmpcSettings {
    /// Prediction horizon N in samples (default 5; 1..=200).
    pub horizon: usize,
    /// Sample period delta, s (default 0.01).
    pub dt: f64,
    /// Diagonal state weight Q on `e = X_d - X` (default [1e3, 2e3, 1e3, 2e4, 1e2, 1e2, 1e2, 1e2]).
    pub q: [f64; 8],
    /// Diagonal thrust weight R (default 1e-4 for each thruster).
    pub r: [f64; 6],
    /// Diagonal terminal weight P (default [2e5, 2e6, 2e5, 1e7, 10, 10, 10, 10]; the
    /// paper lists seven entries, the eighth equals the other velocity weights).
    pub p: [f64; 8],
    /// Diagonal input-rate weight S on `U_k - U_{k-1}` (default 0: off, as in the paper).
    pub s: [f64; 6],
    /// Velocity box `[|u|, |v|, |w|, |r|]` in m/s and rad/s (default [2.5, 2, 2, 1]).
    pub velocity_bounds: [f64; 4],
    /// Terminal set level eps^2: `||e_N||_P^2 <= eps^2` (default 2, the paper's Omega_eps).
    pub terminal_eps2: f64,
    /// Linear penalty on the terminal-set slack (default 1e4; large enough to make the
    /// soft constraint exact whenever it can be met).
    pub terminal_slack_linear: f64,
    /// Quadratic penalty on the terminal-set slack (default 1e2).
    pub terminal_slack_quadratic: f64,
    /// Linear penalty on each velocity-box slack (one per velocity row and stage,
    /// the acados softening) (default 1e6).
    pub box_slack_linear: f64,
    /// Quadratic penalty on each velocity-box slack (default 1e6).
    pub box_slack_quadratic: f64,
    /// Disturbance bound d for the Gronwall tightening of the velocity box, in the
    /// units of the state derivative (default 0: no tightening).
    pub disturbance_bound: f64,
    /// Lipschitz constant H of the dynamics used by the tightening, 1/s (default 1).
    pub lipschitz: f64,
    /// SQP stop tolerance (default 1e-6) on the largest multiple-shooting defect and on
    /// the cost change of the last step relative to max(1, cost).
    pub kkt_tol: f64,
    /// SQP iteration cap (default 10).
    pub max_iter: usize,
    /// Real-time iteration: exactly one QP per solve (default false). With the
    /// event trigger, for short horizons only: Case I ETQMPC tracks as with the
    /// converged SQP up to N = 20 at 0.7x the controller CPU (N = 5), but from
    /// N = 50 up its MSE grows by 1.5-900x (median over 16 perturbed starts;
    /// docs/performance.md). An unconverged plan predicts its own states exactly
    /// on the nominal model, so no deviation triggers its re-solve and it runs open
    /// loop until its horizon is used up. Periodic MPC re-solves every tick and
    /// tracks alike with it (measured at N = 5 and 100).
    pub rti: bool,
    /// Backtracking line search on an l1 merit function (default true): with the
    /// terminal-set slack active the cost is dominated by a norm, and full steps
    /// can cycle between saturated thrust patterns.
    pub line_search: bool,
    /// From this horizon up, adjoint-based SQP iterations (Riccati solver
    /// only; default 10; 1..=201: 1 at every horizon, 201 at none): from the
    /// third iteration on, once the last step changed the cost by less than
    /// 1e-4 (relative) and the last QP's solution held thrust bounds alone
    /// (velocity box and terminal cone inactive), the QP keeps the last
    /// linearisation's Jacobians, and with them the factorisation of its
    /// active set (the factorisation only where the active-set Newton,
    /// `qp_active_set`, solves it), while one adjoint sweep corrects its
    /// gradient to the NLP's exact one at the new guess. The fixed point is the NLP's, so the
    /// converged answer stays (within 1e-9 of Umax at N = 100); the iteration
    /// costs the sweep and a Riccati pass instead of the Jacobians and a
    /// factorisation. Measured on `make bench`'s replay (instructions per
    /// solve, same iterations either way): -6 % at N = 10, -13 % at 20, -18 %
    /// at 100; at N = 5, where 2 of its 220 solves take a third iteration, none.
    /// Case I's closed loop at N = 5 reaches 59 in 725 solves, so it saves
    /// nothing there, while its 1e-9 differences move the quantized trigger
    /// decisions (725 solves against 741): off below N = 10.
    pub adjoint_iterations_min_horizon: usize,
    /// Interior-point tolerance of the QP solver (gap and feasibility) (default 1e-9).
    pub qp_tol: f64,
    /// Iteration cap of the QP solver (default 100).
    pub qp_max_iter: u32,
    /// Static regularisation of the QP's KKT system (default 1e-13; Clarabel's own
    /// default is 1e-8). With R = 1e-4 the cost curvature along the null space of
    /// Theta is 2 dt R = 2e-6, so 1e-8 (after equilibration) damps every step in that
    /// direction and the SQP converges only linearly (about 0.7 per iteration, hitting
    /// the iteration cap); at 1e-13 it converges in 2-3 iterations.
    pub qp_static_regularization: f64,
    /// QP solver: `"riccati"` (default; falls back to Clarabel when it reports
    /// trouble) or `"clarabel"`. The Riccati solver needs `s = 0`.
    pub qp_solver: QpSolverKind,
    /// Riccati solver only: solve each QP after the first of an SQP solve by an
    /// active-set Newton from the last QP's active set (thrust bounds held,
    /// velocity rows and the terminal cone each inside, on their bound or
    /// beyond it), accepted only where it meets the QP's optimality
    /// conditions, the interior point otherwise; the interior point crosses
    /// over to the Newton once and has its answer polished by it, every QP
    /// (default true: Case I ETQMPC's controller CPU is 0.5-0.85x the
    /// interior point's alone, paired runs of `make bench`; false gives the
    /// interior point alone, as before the Newton).
    pub qp_active_set: bool,
    /// Riccati solver only: from this horizon up, the active-set Newton is tried
    /// on the first QP of each SQP solve too, from the thrusts the warm start
    /// (the shifted plan) holds at a bound and the terminal cone inactive;
    /// verified as above, the interior point where it does not verify
    /// (default 8; 1..=201: 1 tries it at every horizon, 201 at none). The guess
    /// fails where the terminal slack is active at the solution, which on Case
    /// I's quantized feedback is common at short horizons and rare at long ones
    /// (ETQMPC: in 53 % of the solves at N = 5, 37 % at 6, 14 % at 7, 8 % at 8,
    /// 4 % at 10, none at 100). Case I closed loop, six rounds of
    /// `etqmpc-bench closed-loop --horizon N` on against off, CPU per simulated
    /// s, median round (docs/performance.md): ETQMPC +15 % at N = 5, +9 % at
    /// 6, 0 at 7, -3 % at 8, -13 % at 10, -6 % at 20; periodic MPC +11 %, -7 %,
    /// then -19..-24 % from N = 7 up; at N = 100 periodic MPC's p99 solve falls
    /// from 2.5-2.9 to 0.7-1.0 ms.
    pub qp_first_active_set_min_horizon: usize,
    /// From this horizon up, a solve whose plan has run out (the trigger's
    /// horizon expiry, or the first solve after the local law held the
    /// vehicle: shift >= N, where the shifted plan holds its last thrust over
    /// the whole horizon) starts from the local law's rollout along the
    /// references where that has the lower NLP cost: the dual-mode warm start
    /// (default 10; 1..=201: 1 at every horizon, 201 at none); or, where the
    /// rollout of the law's thrust on the references themselves costs less
    /// than both, on the references with the law's rollout thrust
    /// (`Nmpc::solve_from_law`). It saves SQP
    /// iterations (Case I at N = 100, exact feedback: second longest of its
    /// 26 solves 0.9-1.6 ms against 6.0-6.8 in four paired rounds of
    /// `etqmpc-bench closed-loop --horizon 100`; the longest, at t = 6.54 s
    /// where the held thrust costs less than the law's rollout, took 4-7 ms
    /// and takes 1.4 ms on the references), and tracks
    /// as well as the held thrust from N = 8 up: over 16 perturbed Case I
    /// starts its position MSE over the held thrust's has median 0.97-1.05 at
    /// N = 8-100 with sigma 0.006 and 0.015. At N = 5 with sigma = 0.015, where
    /// every solve is such a re-solve, it is 1.18 (worse in 11 of 16); both
    /// guesses reach the same NLP cost there, and the plans they reach differ
    /// where the cost hardly sees them (R = 1e-4), which each plan's N ticks
    /// of open loop then show (docs/performance.md).
    pub law_warm_start_min_horizon: usize,
}

impl Default for NmpcSettings {
    fn default() -> Self {
        Self {
            horizon: 5,
            dt: 0.01,
            q: [1e3, 2e3, 1e3, 2e4, 1e2, 1e2, 1e2, 1e2],
            r: [1e-4; 6],
            p: [2e5, 2e6, 2e5, 1e7, 10.0, 10.0, 10.0, 10.0],
            s: [0.0; 6],
            velocity_bounds: [2.5, 2.0, 2.0, 1.0],
            terminal_eps2: 2.0,
            terminal_slack_linear: 1e4,
            terminal_slack_quadratic: 1e2,
            box_slack_linear: 1e6,
            box_slack_quadratic: 1e6,
            disturbance_bound: 0.0,
            lipschitz: 1.0,
            kkt_tol: 1e-6,
            max_iter: 10,
            rti: false,
            line_search: true,
            adjoint_iterations_min_horizon: 10,
            qp_tol: 1e-9,
            qp_max_iter: 100,
            qp_static_regularization: 1e-13,
            qp_solver: QpSolverKind::Riccati,
            qp_active_set: true,
            qp_first_active_set_min_horizon: 8,
            law_warm_start_min_horizon: 10,
        }
    }
}

/// Largest horizon accepted (memory is sized up front from it).
pub const MAX_HORIZON: usize = 200;

/// A `*_min_horizon` setting that switches its feature on at every horizon.
pub const MIN_HORIZON_ALWAYS: usize = 1;

/// A `*_min_horizon` setting that switches its feature on at none.
pub const MIN_HORIZON_NEVER: usize = MAX_HORIZON + 1;

/// A `*_min_horizon` setting that switches its feature on at every horizon
/// (`on`) or at none, whatever the default's threshold says.
pub fn min_horizon_everywhere(on: bool) -> usize {
    if on {
        MIN_HORIZON_ALWAYS
    } else {
        MIN_HORIZON_NEVER
    }
}

impl NmpcSettings {
    pub fn validate(&self) -> Result<(), ConfigError> {
        error::int_in_range("horizon", self.horizon, 1, MAX_HORIZON)?;
        error::in_range("dt", self.dt, 1e-4, 1.0)?;
        use error::MAX_WEIGHT as W;
        error::all_positive("q", &self.q, W)?;
        error::all_positive("r", &self.r, W)?;
        error::all_positive("p", &self.p, W)?;
        error::all_non_negative("s", &self.s, W)?;
        error::all_positive("velocity_bounds", &self.velocity_bounds, 100.0)?;
        error::positive("terminal_eps2", self.terminal_eps2, W)?;
        error::non_negative("terminal_slack_linear", self.terminal_slack_linear, W)?;
        error::positive("terminal_slack_quadratic", self.terminal_slack_quadratic, W)?;
        error::non_negative("box_slack_linear", self.box_slack_linear, W)?;
        error::positive("box_slack_quadratic", self.box_slack_quadratic, W)?;
        error::non_negative("disturbance_bound", self.disturbance_bound, 1e6)?;
        error::positive("lipschitz", self.lipschitz, 1e6)?;
        error::in_range("kkt_tol", self.kkt_tol, 1e-14, 1.0)?;
        error::int_in_range("max_iter", self.max_iter, 1, 1000)?;
        error::in_range("qp_tol", self.qp_tol, 1e-14, 1e-3)?;
        error::in_range(
            "qp_static_regularization",
            self.qp_static_regularization,
            1e-16,
            1e-4,
        )?;
        error::int_in_range(
            "qp_first_active_set_min_horizon",
            self.qp_first_active_set_min_horizon,
            MIN_HORIZON_ALWAYS,
            MIN_HORIZON_NEVER,
        )?;
        error::int_in_range(
            "law_warm_start_min_horizon",
            self.law_warm_start_min_horizon,
            MIN_HORIZON_ALWAYS,
            MIN_HORIZON_NEVER,
        )?;
        error::int_in_range(
            "adjoint_iterations_min_horizon",
            self.adjoint_iterations_min_horizon,
            MIN_HORIZON_ALWAYS,
            MIN_HORIZON_NEVER,
        )?;
        if self.qp_max_iter == 0 {
            return Err(ConfigError::new("qp_max_iter", "must be >= 1, got 0"));
        }
        if self.qp_solver == QpSolverKind::Riccati {
            if let Some(i) = self.s.iter().position(|v| *v != 0.0) {
                return Err(ConfigError::new(
                    format!("s[{i}]"),
                    "must be 0 with qp_solver = \"riccati\" (its recursion has no input-rate \
                     term); set qp_solver = \"clarabel\" to use an input-rate weight",
                ));
            }
        }
        // The tightened box must stay non-empty over the whole horizon.
        for (i, &b) in self.velocity_bounds.iter().enumerate() {
            let margin = self.tightening(self.horizon, 4 + i);
            if margin >= b {
                return Err(ConfigError::new(
                    "disturbance_bound",
                    format!(
                        "tightens velocity_bounds[{i}] = {b} by {margin:.4} at the horizon end, \
                         leaving an empty box; lower it or the horizon"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Gronwall tightening of state channel `channel` at prediction step `k` (paper
    /// eq. 21): a deviation whose P-norm grows as `d sqrt(lmax(P)) / H (e^{H k dt} - 1)`
    /// bounds the channel's own deviation by that over `sqrt(P_ii)`.
    pub fn tightening(&self, k: usize, channel: usize) -> f64 {
        if self.disturbance_bound == 0.0 {
            return 0.0;
        }
        let lmax = self.p.iter().cloned().fold(0.0, f64::max);
        let h = self.lipschitz;
        let r = self.disturbance_bound * lmax.sqrt() / h * ((h * k as f64 * self.dt).exp() - 1.0);
        r / self.p[channel].sqrt()
    }

    /// Whether the first QP of each solve tries the active-set Newton
    /// (`qp_first_active_set_min_horizon`).
    pub fn first_qp_active_set(&self) -> bool {
        self.horizon >= self.qp_first_active_set_min_horizon
    }

    /// Whether a solve whose plan has run out may start from the local law's
    /// rollout (`law_warm_start_min_horizon`).
    pub fn law_warm_start(&self) -> bool {
        self.horizon >= self.law_warm_start_min_horizon
    }

    /// Whether the SQP may take adjoint iterations
    /// (`adjoint_iterations_min_horizon`).
    pub fn adjoint_iterations(&self) -> bool {
        self.horizon >= self.adjoint_iterations_min_horizon
    }

    /// `V(e) = ||e||_P^2` with the terminal weight (the dual-mode switch uses it too).
    pub fn terminal_value(&self, e: &crate::State) -> f64 {
        e.iter()
            .zip(self.p.iter())
            .map(|(ei, pi)| pi * ei * ei)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_paper_values() {
        let s = NmpcSettings::default();
        s.validate().unwrap();
        assert_eq!(s.horizon, 5);
        assert_eq!(s.p[7], 10.0);
        assert_eq!(s.tightening(5, 4), 0.0);
        // The default horizon is below the first QP's Newton threshold.
        assert!(!s.first_qp_active_set());
        let long = NmpcSettings {
            horizon: 8,
            ..Default::default()
        };
        assert!(long.first_qp_active_set());
        let never = NmpcSettings {
            horizon: MAX_HORIZON,
            qp_first_active_set_min_horizon: MIN_HORIZON_NEVER,
            ..Default::default()
        };
        never.validate().unwrap();
        assert!(!never.first_qp_active_set());
        assert_eq!(min_horizon_everywhere(false), MIN_HORIZON_NEVER);
        let always = NmpcSettings {
            horizon: 1,
            qp_first_active_set_min_horizon: min_horizon_everywhere(true),
            ..Default::default()
        };
        assert!(always.first_qp_active_set());
        // The law's warm start: off at the default N = 5, on from N = 10.
        assert!(!s.law_warm_start());
        assert!(NmpcSettings {
            horizon: 10,
            ..Default::default()
        }
        .law_warm_start());
        assert!(!NmpcSettings {
            horizon: MAX_HORIZON,
            law_warm_start_min_horizon: MIN_HORIZON_NEVER,
            ..Default::default()
        }
        .law_warm_start());
        // The adjoint iterations: off at the default N = 5, on from N = 10.
        assert!(!s.adjoint_iterations());
        assert!(NmpcSettings {
            horizon: 10,
            ..Default::default()
        }
        .adjoint_iterations());
    }

    #[test]
    fn invalid_values_name_field() {
        let bad = |f: fn(&mut NmpcSettings)| {
            let mut s = NmpcSettings::default();
            f(&mut s);
            s.validate().unwrap_err().field
        };
        assert_eq!(bad(|s| s.horizon = 0), "horizon");
        assert_eq!(bad(|s| s.q[2] = 0.0), "q[2]");
        assert_eq!(bad(|s| s.p[0] = -1.0), "p[0]");
        assert_eq!(bad(|s| s.dt = f64::NAN), "dt");
        assert_eq!(bad(|s| s.disturbance_bound = 1e3), "disturbance_bound");
        assert_eq!(bad(|s| s.s[2] = 1e-3), "s[2]");
        // Every `*_min_horizon` setting, just outside [ALWAYS, NEVER] on both sides.
        type Field = fn(&mut NmpcSettings) -> &mut usize;
        let min_horizons: [(&str, Field); 3] = [
            ("qp_first_active_set_min_horizon", |s| {
                &mut s.qp_first_active_set_min_horizon
            }),
            ("law_warm_start_min_horizon", |s| {
                &mut s.law_warm_start_min_horizon
            }),
            ("adjoint_iterations_min_horizon", |s| {
                &mut s.adjoint_iterations_min_horizon
            }),
        ];
        for (field, value) in min_horizons {
            for outside in [MIN_HORIZON_ALWAYS - 1, MIN_HORIZON_NEVER + 1] {
                let mut s = NmpcSettings::default();
                *value(&mut s) = outside;
                assert_eq!(s.validate().unwrap_err().field, field, "{outside}");
            }
        }
        let rate_on_clarabel = NmpcSettings {
            s: [1e-3; 6],
            qp_solver: QpSolverKind::Clarabel,
            ..Default::default()
        };
        rate_on_clarabel.validate().unwrap();
    }

    #[test]
    fn tightening_grows_with_horizon() {
        let s = NmpcSettings {
            disturbance_bound: 0.01,
            ..Default::default()
        };
        s.validate().unwrap();
        let (a, b) = (s.tightening(1, 4), s.tightening(5, 4));
        assert!(a > 0.0 && b > 4.9 * a, "{a} {b}");
    }
}
