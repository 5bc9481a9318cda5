//! The QP without its inequalities, tried before the interior point: one Riccati
//! factorisation and one pass. Where its solution meets every inequality (thrust
//! and velocity boxes with zero slacks, the terminal set with a zero slack), it is
//! the QP's solution, exactly: with all inequality multipliers zero except the
//! slacks' own sign rows (priced by `l1`, the slacks at zero) it satisfies the KKT
//! conditions, and the QP is strictly convex in the thrust. Closed-loop QPs near
//! the reference are mostly of this kind; the others cost one pass more.

use super::cache::RiccatiCache;
use super::Mat8;
use crate::nmpc::qp::{QpData, VEL};

impl RiccatiCache {
    /// Solve the equality-constrained QP from the zero point that `reset_point` left;
    /// on success (finite and feasible) the solution is in `pt` and true is
    /// returned, otherwise `pt` is left as it was.
    pub fn solve_unconstrained(&mut self, d: &QpData) -> bool {
        let n = self.n;
        self.r_red.copy_from_slice(&self.r_diag);
        self.q_red.copy_from_slice(&d.q_diag);
        self.p_mat[n] = Mat8::from_diagonal(&d.q_diag[n]);
        if !self.factor(d) {
            return false;
        }
        // The active-set Newton's factorisation on the empty set, too.
        self.factored_on_set = true;
        self.factored_held.iter_mut().for_each(|h| *h = [0; 6]);
        // Gradients and dynamics residuals at the zero point (x_0 = dx0 fixed).
        self.g_u.copy_from_slice(&self.r_lin);
        self.g_x.copy_from_slice(&d.q_lin);
        self.p_vec[n] = d.q_lin[n];
        for k in 0..n {
            self.res.y[k] = -d.c[k];
        }
        self.res.y[0] -= d.a[0] * d.dx0;
        self.riccati_pass(d);
        if !self.feasible(d) {
            return false;
        }
        let (pt, dir) = (&mut self.pt, &self.dir);
        pt.x[1..].copy_from_slice(&dir.x[1..]);
        pt.u.copy_from_slice(&dir.u);
        pt.y.copy_from_slice(&dir.y);
        pt.sv.iter_mut().for_each(|v| v.fill(0.0));
        pt.st = 0.0;
        true
    }

    /// Whether the direction in `dir` is finite and meets every inequality.
    fn feasible(&self, d: &QpData) -> bool {
        let dir = &self.dir;
        for k in 0..self.n {
            let (u, x) = (&dir.u[k], &dir.x[k + 1]);
            for i in 0..6 {
                // Also false for NaN.
                if !(u[i] >= self.u_lb[k][i] && u[i] <= self.u_ub[k][i]) {
                    return false;
                }
            }
            for c in 0..4 {
                let v = x[VEL + c];
                if !(v >= d.v_lb[k][c] && v <= d.v_ub[k][c]) {
                    return false;
                }
            }
        }
        d.terminal_error(&dir.x[self.n]).norm() <= d.term_radius
            && dir.x.iter().flatten().all(|v| v.is_finite())
    }
}
