//! The SQP subproblem: one stage-structured QP, defined once here ([`QpData`])
//! and solved by either backend, so both provably solve the same problem:
//! - [`ClarabelQp`]: the general conic solver (the reference, and the fallback);
//! - [`crate::nmpc::riccati::RiccatiQp`]: a primal-dual interior-point method
//!   whose Newton systems are solved by a Riccati recursion over the stages.
//!
//! The QP, in deltas around the SQP guess (k = 0..N-1 unless stated):
//!
//! ```text
//! min  sum_{k=0}^{N}   0.5 dx_k' diag(q_diag_k) dx_k + q_lin_k' dx_k
//!    + sum_{k=0}^{N-1} 0.5 du_k' diag(r_diag_k) du_k + r_lin_k' du_k
//!    + 0.5 sum_{k=0}^{N-1} (du_k - du_{k-1})' diag(rate) (du_k - du_{k-1}),  du_{-1} = 0
//!    + sum_{k=1}^{N} sum_c (box_l1 sv_{k,c} + box_l2 sv_{k,c}^2)
//!    + term_l1 st + term_l2 st^2
//! s.t. dx_0 = dx0,  dx_{k+1} = A_k dx_k + B_k du_k + c_k,
//!      u_lb_k <= du_k <= u_ub_k                         (hard),
//!      v_lb_k - sv_k <= dx_k[4..8] <= v_ub_k + sv_k,  sv_k >= 0,  k = 1..N (soft),
//!      || diag(term_scale) (term_center - dx_N) || <= term_radius + st,  st >= 0.
//! ```
//!
//! Softening: one slack per velocity-box row and stage (both sides of a row share
//! it: only one side can be violated), each priced `l1 s + l2 s^2`, the usual
//! acados formulation. It keeps every slack local to its stage, which the Riccati
//! recursion needs (one slack shared by all stages would couple them).

mod clarabel;

pub use clarabel::ClarabelQp;

use super::settings::NmpcSettings;
use crate::model::{InputJacobian, State, StateJacobian};
use crate::thrusters::Thrust;
use nalgebra::SVector;

/// The four velocity components `[u, v, w, r]` of a state (indices 4..8).
pub type Velocity = SVector<f64, 4>;
/// Index of the first velocity component in [`State`].
pub const VEL: usize = 4;

/// Data of one SQP linearisation, filled by the caller.
pub struct Linearization<'a> {
    /// Measured initial state.
    pub x0: &'a State,
    /// Current guess of states (N+1) and thrusts (N).
    pub xs: &'a [State],
    pub us: &'a [Thrust],
    /// Wrapped tracking errors `X_d,k - X_k` at the guess (N+1).
    pub errors: &'a [State],
    /// Stage Jacobians (N) and defects `F(X_k, U_k) - X_{k+1}` (N).
    pub a: &'a [StateJacobian],
    pub b: &'a [InputJacobian],
    pub defects: &'a [State],
    /// Thrust applied before the horizon, for the rate weight.
    pub u_prev: &'a Thrust,
    /// Thruster bound, N.
    pub u_max: f64,
    /// Whether `a` and `b` are the last fill's, unchanged (the SQP's adjoint
    /// iteration keeps its Jacobians): they are then not copied again, and
    /// [`QpData::jacobians_kept`] says so to the solver.
    pub jacobians_kept: bool,
}

/// The stage-structured QP (see the module docs); every vector is sized for the
/// horizon at construction and overwritten in place.
#[derive(Debug, Clone)]
pub struct QpData {
    pub n: usize,
    /// Fixed initial step `dx_0`.
    pub dx0: State,
    /// Dynamics, k = 0..N-1.
    pub a: Vec<StateJacobian>,
    pub b: Vec<InputJacobian>,
    pub c: Vec<State>,
    /// State cost, k = 0..=N (the k = 0 term is a constant).
    pub q_diag: Vec<State>,
    pub q_lin: Vec<State>,
    /// Thrust cost, k = 0..N-1.
    pub r_diag: Vec<Thrust>,
    pub r_lin: Vec<Thrust>,
    /// Hessian of the input-rate term (Clarabel only; the Riccati path needs zero).
    pub rate: Thrust,
    /// Hard thrust-step bounds, k = 0..N-1.
    pub u_lb: Vec<Thrust>,
    pub u_ub: Vec<Thrust>,
    /// Soft velocity-step bounds of stage k = 1..=N, stored at index k - 1.
    pub v_lb: Vec<Velocity>,
    pub v_ub: Vec<Velocity>,
    pub box_l1: f64,
    pub box_l2: f64,
    /// Terminal cone `||diag(term_scale)(term_center - dx_N)|| <= term_radius + st`.
    pub term_scale: State,
    pub term_center: State,
    pub term_radius: f64,
    pub term_l1: f64,
    pub term_l2: f64,
    /// Typical magnitude of a thrust step (N); the Riccati solver works in thrust
    /// divided by it so that newtons and metres are of one size.
    pub u_scale: f64,
    /// Whether `a`, `b` (and so, the weights being constant, every matrix of the
    /// QP) hold the same values as in the last QP filled: a solver may then
    /// reuse a factorisation it made of them.
    pub jacobians_kept: bool,
}

impl QpData {
    /// Zero data for horizon `n` with the constant parts (weights, penalties,
    /// terminal cone) taken from the settings.
    pub fn new(st: &NmpcSettings) -> Self {
        let n = st.horizon;
        let dt = st.dt;
        let q = State::from_column_slice(&st.q) * (2.0 * dt);
        let p = State::from_column_slice(&st.p) * 2.0;
        let mut q_diag = vec![q; n + 1];
        q_diag[n] = p;
        let r = Thrust::from_column_slice(&st.r) * (2.0 * dt);
        let rate = Thrust::from_column_slice(&st.s) * (2.0 * dt);
        Self {
            n,
            dx0: State::zeros(),
            a: vec![StateJacobian::zeros(); n],
            b: vec![InputJacobian::zeros(); n],
            c: vec![State::zeros(); n],
            q_diag,
            q_lin: vec![State::zeros(); n + 1],
            r_diag: vec![r; n],
            r_lin: vec![Thrust::zeros(); n],
            rate,
            u_lb: vec![Thrust::zeros(); n],
            u_ub: vec![Thrust::zeros(); n],
            v_lb: vec![Velocity::zeros(); n],
            v_ub: vec![Velocity::zeros(); n],
            box_l1: st.box_slack_linear,
            box_l2: st.box_slack_quadratic,
            term_scale: State::from_column_slice(&st.p).map(f64::sqrt),
            term_center: State::zeros(),
            term_radius: st.terminal_eps2.sqrt(),
            term_l1: st.terminal_slack_linear,
            term_l2: st.terminal_slack_quadratic,
            u_scale: 1.0,
            jacobians_kept: false,
        }
    }

    /// Overwrite the per-linearisation parts from the SQP's guess.
    pub fn fill(&mut self, st: &NmpcSettings, lin: &Linearization) {
        let n = self.n;
        let dt = st.dt;
        self.dx0 = lin.x0 - lin.xs[0];
        self.u_scale = lin.u_max;
        for k in 0..=n {
            let w = &self.q_diag[k];
            self.q_lin[k] = -w.component_mul(&lin.errors[k]);
        }
        for k in 0..n {
            if !lin.jacobians_kept {
                self.a[k] = lin.a[k];
                self.b[k] = lin.b[k];
            }
            self.c[k] = lin.defects[k];
            let mut g = self.r_diag[k].component_mul(&lin.us[k]);
            for i in 0..6 {
                if st.s[i] > 0.0 {
                    let prev = if k == 0 {
                        lin.u_prev[i]
                    } else {
                        lin.us[k - 1][i]
                    };
                    g[i] += 2.0 * dt * st.s[i] * (lin.us[k][i] - prev);
                    if k + 1 < n {
                        g[i] -= 2.0 * dt * st.s[i] * (lin.us[k + 1][i] - lin.us[k][i]);
                    }
                }
            }
            self.r_lin[k] = g;
            self.u_ub[k] = Thrust::from_element(lin.u_max) - lin.us[k];
            self.u_lb[k] = Thrust::from_element(-lin.u_max) - lin.us[k];
        }
        for k in 1..=n {
            for c in 0..4 {
                let ub = st.velocity_bounds[c] - st.tightening(k, VEL + c);
                let v = lin.xs[k][VEL + c];
                self.v_ub[k - 1][c] = ub - v;
                self.v_lb[k - 1][c] = -ub - v;
            }
        }
        self.term_center = lin.errors[n];
        self.jacobians_kept = lin.jacobians_kept;
    }

    /// Whether every number in the data is finite and every bound pair ordered.
    pub fn is_valid(&self) -> bool {
        // Folds with `&`, not `&&` or `all`: without the early exits the
        // compiler vectorises them. This runs once per QP over every entry,
        // about 170 per stage: with the early exits it was about 8 % of the
        // N = 100 replay's instructions, now 2 % (callgrind).
        fn finite(v: &[f64]) -> bool {
            v.iter().fold(true, |ok, x| ok & x.is_finite())
        }
        fn all_finite<T: AsRef<[f64]>>(v: &[T]) -> bool {
            v.iter().fold(true, |ok, m| ok & finite(m.as_ref()))
        }
        fn below<T: AsRef<[f64]>>(lo: &[T], hi: &[T], strict: bool) -> bool {
            lo.iter().zip(hi).fold(true, |ok, (l, h)| {
                let (l, h) = (l.as_ref(), h.as_ref());
                ok & l
                    .iter()
                    .zip(h)
                    .fold(true, |o, (a, b)| o & if strict { a < b } else { a <= b })
            })
        }
        all_finite(&self.a)
            & all_finite(&self.b)
            & all_finite(&self.c)
            & all_finite(&self.r_diag)
            & all_finite(&self.r_lin)
            & below(&self.u_lb, &self.u_ub, true)
            & below(&self.v_lb, &self.v_ub, false)
            & all_finite(&self.q_diag)
            & all_finite(&self.q_lin)
            & finite(self.dx0.as_slice())
            & finite(self.term_scale.as_slice())
            & finite(self.term_center.as_slice())
            & finite(&[
                self.term_radius,
                self.term_l1,
                self.term_l2,
                self.box_l1,
                self.box_l2,
                self.u_scale,
            ])
    }

    /// The terminal set's scaled error `e = W (c - dx_N)` at a terminal state
    /// delta `xn`: the set is `|e| <= radius + st`.
    pub fn terminal_error(&self, xn: &State) -> State {
        self.term_scale.component_mul(&(self.term_center - xn))
    }

    /// The objective of the QP at a point.
    pub fn objective(&self, sol: &QpSolution) -> f64 {
        let mut j = 0.0;
        for k in 0..=self.n {
            let x = &sol.dx[k];
            j += 0.5 * x.dot(&self.q_diag[k].component_mul(x)) + self.q_lin[k].dot(x);
        }
        for k in 0..self.n {
            let u = &sol.du[k];
            j += 0.5 * u.dot(&self.r_diag[k].component_mul(u)) + self.r_lin[k].dot(u);
            // k = 0 against the thrust applied before, which is data (du_{-1} = 0).
            let d = if k > 0 { u - sol.du[k - 1] } else { *u };
            j += 0.5 * d.dot(&self.rate.component_mul(&d));
            j += sol.sv[k]
                .iter()
                .map(|s| self.box_l1 * s + self.box_l2 * s * s)
                .sum::<f64>();
        }
        j + self.term_l1 * sol.st + self.term_l2 * sol.st * sol.st
    }
}

/// A QP solution (the SQP step): stage by stage.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    /// `dx_k`, k = 0..=N.
    pub dx: Vec<State>,
    /// `du_k`, k = 0..N-1.
    pub du: Vec<Thrust>,
    /// Velocity-box slacks of stage k = 1..=N at index k - 1.
    pub sv: Vec<Velocity>,
    /// Terminal-set slack.
    pub st: f64,
}

impl QpSolution {
    pub fn new(n: usize) -> Self {
        Self {
            dx: vec![State::zeros(); n + 1],
            du: vec![Thrust::zeros(); n],
            sv: vec![Velocity::zeros(); n],
            st: 0.0,
        }
    }

    pub fn is_finite(&self) -> bool {
        self.dx.iter().flatten().all(|v| v.is_finite())
            && self.du.iter().flatten().all(|v| v.is_finite())
            && self.sv.iter().flatten().all(|v| v.is_finite())
            && self.st.is_finite()
    }

    /// Largest velocity-box slack.
    pub fn max_box_slack(&self) -> f64 {
        self.sv.iter().flatten().fold(0.0_f64, |m, v| m.max(*v))
    }
}

/// How a QP solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    Solved,
    /// Solved to a reduced accuracy (Clarabel's `AlmostSolved`).
    AlmostSolved,
    /// The iteration cap was reached first.
    MaxIterations,
    /// Reported primal or dual infeasible (with the slacks, only bad data does this).
    Infeasible,
    /// A factorisation failed or a non-finite number appeared.
    NumericalError,
    /// The data is not finite or has an empty bound interval.
    InvalidData,
    /// The data has a term this solver does not handle (the Riccati path and `rate`).
    Unsupported,
}

/// Outcome of one QP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpOutcome {
    pub status: QpStatus,
    pub iterations: u32,
}

impl QpOutcome {
    pub fn failed(status: QpStatus) -> Self {
        Self {
            status,
            iterations: 0,
        }
    }

    pub fn solved(&self) -> bool {
        matches!(self.status, QpStatus::Solved | QpStatus::AlmostSolved)
    }
}
