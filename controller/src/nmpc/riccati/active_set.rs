//! Active-set Newton for a QP that differs from the last one solved by one SQP
//! step: the thrust bounds active at the last solution are held as equalities
//! (their columns eliminated from B), the terminal cone is taken as inactive or
//! in its penalty regime (slack > 0: the smooth cost l1 s + l2 s^2 of
//! s = |e| - r, Newton on its exact Hessian), and the equality-constrained QP is
//! solved by Riccati passes. The result is accepted only if it meets the QP's
//! optimality conditions (free thrusts inside their box, the held ones'
//! multipliers of the right sign, velocity box inactive, cone regime
//! consistent); the set is corrected a few times, else the caller runs the
//! interior point.

use super::cache::RiccatiCache;
use super::{Mat8, Mat86};
use crate::model::State;
use crate::nmpc::qp::{QpData, VEL};
use crate::thrusters::Thrust;

/// Which inequalities are held active.
#[derive(Debug, Clone)]
pub struct ActiveSet {
    /// Per stage and thruster: 1 at the upper bound, -1 at the lower, 0 free.
    pub thrust: Vec<[i8; 6]>,
    /// The terminal cone in its penalty regime (slack > 0).
    pub cone_penalty: bool,
    /// Whether the set describes a solution (the last solve's).
    pub ready: bool,
    /// Scratch: B with the held columns zeroed.
    b_free: Vec<Mat86>,
}

impl ActiveSet {
    /// Everything free, the cone inactive: the set of an unconstrained solution.
    pub fn clear(&mut self) {
        self.thrust.iter_mut().for_each(|t| *t = [0; 6]);
        self.cone_penalty = false;
    }

    pub fn new(n: usize) -> Self {
        Self {
            thrust: vec![[0; 6]; n],
            cone_penalty: false,
            ready: false,
            b_free: vec![Mat86::zeros(); n],
        }
    }
}

/// Newton steps per set (the cone's penalty converges in 2-4 from the last
/// solution), and sets tried per solve (the first and up to three corrections).
const MAX_NEWTON: usize = 8;
const MAX_SETS: usize = 4;

impl RiccatiCache {
    /// The active set of the interior-point solution in `pt`: a bound is active
    /// where its multiplier exceeds its slack (a warm `load` keeps both).
    /// False where a velocity row is active or the cone sits on its boundary
    /// with a zero slack: the Newton here models neither.
    pub fn guess_active_set(&self, set: &mut ActiveSet) -> bool {
        let pt = &self.pt;
        for k in 0..self.n {
            let (s, z) = (&pt.su[k], &pt.zu[k]);
            for i in 0..6 {
                set.thrust[k][i] = if z[i] > s[i] {
                    1
                } else if z[6 + i] > s[6 + i] {
                    -1
                } else {
                    0
                };
            }
            let (s, z) = (&pt.sb[k], &pt.zb[k]);
            if (0..8).any(|r| z[r] > s[r]) {
                return false;
            }
        }
        set.cone_penalty = pt.st > 1e-9;
        if !set.cone_penalty && pt.zc[0] > pt.sc[0] {
            return false;
        }
        true
    }

    /// Solve `d` on `set` from the zero point `load` left (x_0 = dx0):
    /// `Some(factorisations)` with the solution in `pt` (primal, dynamics
    /// multipliers, slacks) and `set` then the solution's; `None` leaves `pt`'s
    /// primal and multipliers unspecified (the caller restarts cold).
    pub fn solve_active_set(&mut self, d: &QpData, set: &mut ActiveSet) -> Option<u32> {
        let mut factorisations = 0;
        for _ in 0..MAX_SETS {
            let converged = self.newton_on_set(d, set, &mut factorisations)?;
            if !converged {
                return None;
            }
            if self.correct_set(d, set)? {
                // Optimal on this set.
                let n = self.n;
                let e = d.term_scale.component_mul(&(d.term_center - self.pt.x[n]));
                self.pt.st = if set.cone_penalty {
                    e.norm() - d.term_radius
                } else {
                    0.0
                };
                self.pt.sv.iter_mut().for_each(|v| v.fill(0.0));
                return Some(factorisations);
            }
        }
        None
    }

    /// Newton on the equality-constrained QP of `set`, counting factorisations
    /// in `f`: `Some(true)` converged, `Some(false)` not (the cone left its
    /// penalty regime, or 8 steps), `None` a factor not positive definite or a
    /// non-finite step.
    fn newton_on_set(&mut self, d: &QpData, set: &mut ActiveSet, f: &mut u32) -> Option<bool> {
        let n = self.n;
        // Start from zero deltas.
        self.pt.x.iter_mut().for_each(|v| v.fill(0.0));
        self.pt.x[0] = d.dx0;
        self.pt.u.iter_mut().for_each(|v| v.fill(0.0));
        for k in 0..n {
            set.b_free[k] = self.b[k];
            for i in 0..6 {
                if set.thrust[k][i] != 0 {
                    set.b_free[k].column_mut(i).fill(0.0);
                }
            }
        }
        // The states' Hessian is the data's on every step (no state row is held).
        self.q_red.copy_from_slice(&d.q_diag);
        for _ in 0..MAX_NEWTON {
            for k in 0..n {
                let (u, x, xn) = (&self.pt.u[k], &self.pt.x[k], &self.pt.x[k + 1]);
                let mut r = self.r_diag[k];
                let mut g = self.r_diag[k].component_mul(u) + self.r_lin[k];
                let mut y = xn - d.a[k] * x - self.b[k] * u - d.c[k];
                for i in 0..6 {
                    let held = set.thrust[k][i];
                    if held != 0 {
                        let bound = if held > 0 {
                            self.u_ub[k][i]
                        } else {
                            self.u_lb[k][i]
                        };
                        // du_i = bound - u_i, moved into the dynamics' offset.
                        let step = bound - u[i];
                        r[i] = 1.0;
                        g[i] = -step;
                        y -= self.b[k].column(i) * step;
                    }
                }
                self.r_red[k] = r;
                self.g_u[k] = g;
                self.res.y[k] = y;
            }
            for k in 1..n {
                self.g_x[k] = d.q_diag[k].component_mul(&self.pt.x[k]) + d.q_lin[k];
            }
            let xn = self.pt.x[n];
            let mut pn = Mat8::from_diagonal(&d.q_diag[n]);
            let mut gn = d.q_diag[n].component_mul(&xn) + d.q_lin[n];
            if set.cone_penalty {
                let w = &d.term_scale;
                let e = w.component_mul(&(d.term_center - xn));
                let ne = e.norm();
                let s = ne - d.term_radius;
                // Out of the penalty regime (or not finite): not converged on it.
                if s.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                    return Some(false);
                }
                let z = d.term_l1 + 2.0 * d.term_l2 * s;
                // grad |e| = -W e / |e|; Hessian W (I - e e' / |e|^2) W / |e|.
                let g = -w.component_mul(&e) / ne;
                gn += g * z;
                let eh = e / ne;
                let proj = Mat8::identity() - eh * eh.transpose();
                let wm = Mat8::from_diagonal(w);
                pn += wm * proj * wm * (z / ne) + g * g.transpose() * (2.0 * d.term_l2);
            }
            self.p_mat[n] = pn;
            self.p_vec[n] = gn;
            std::mem::swap(&mut self.b, &mut set.b_free);
            let ok = self.factor(d);
            if ok {
                self.riccati_pass(d);
            }
            std::mem::swap(&mut self.b, &mut set.b_free);
            *f += 1;
            if !ok {
                return None;
            }
            // The pass used the zeroed columns: the held thrusts' steps are
            // their `du_i = bound - u_i`, which it returned through r = 1.
            let mut size = 0.0_f64;
            for k in 0..n {
                size = size.max(self.dir.u[k].amax());
                self.pt.u[k] += self.dir.u[k];
                self.pt.x[k + 1] += self.dir.x[k + 1];
                size = size.max(self.dir.x[k + 1].amax());
                self.pt.y[k] = self.dir.y[k];
            }
            if !size.is_finite() {
                return None;
            }
            // Quadratic on this set: one step is exact. With the cone's
            // penalty, until the Newton step is at rounding.
            if !set.cone_penalty || size <= 1e-12 * (1.0 + self.norm_h) {
                return Some(true);
            }
        }
        Some(false)
    }

    /// Check the optimality conditions at `pt` on `set`; true if they hold,
    /// else the set is corrected (violated bounds held, wrong-signed ones
    /// freed, the cone's regime flipped) and false returned; `None` where the
    /// velocity box would bind (not modelled here).
    fn correct_set(&self, d: &QpData, set: &mut ActiveSet) -> Option<bool> {
        let n = self.n;
        let pt = &self.pt;
        let mut ok = true;
        // Multipliers and bounds in the solver's units (thrust / u_scale, so
        // O(1)); 1e-9 is rounding of the Riccati pass with room, far below any
        // multiplier or violation that changes the solution.
        let tol = 1e-9;
        for k in 0..n {
            // Stationarity of the thrust without the bounds: r u + r_lin - B' y.
            let grad: Thrust =
                self.r_diag[k].component_mul(&pt.u[k]) + self.r_lin[k] - self.b[k].tr_mul(&pt.y[k]);
            for i in 0..6 {
                let u = pt.u[k][i];
                match set.thrust[k][i] {
                    1 if grad[i] > tol * (1.0 + grad[i].abs()) => {
                        set.thrust[k][i] = 0;
                        ok = false;
                    }
                    -1 if grad[i] < -tol * (1.0 + grad[i].abs()) => {
                        set.thrust[k][i] = 0;
                        ok = false;
                    }
                    0 if u > self.u_ub[k][i] + tol => {
                        set.thrust[k][i] = 1;
                        ok = false;
                    }
                    0 if u < self.u_lb[k][i] - tol => {
                        set.thrust[k][i] = -1;
                        ok = false;
                    }
                    _ => {}
                }
            }
            let x: &State = &pt.x[k + 1];
            for c in 0..4 {
                let v = x[VEL + c];
                if !(v <= d.v_ub[k][c] && v >= d.v_lb[k][c]) {
                    return None;
                }
            }
        }
        let e = d.term_scale.component_mul(&(d.term_center - pt.x[n]));
        let inside = e.norm() <= d.term_radius;
        if set.cone_penalty == inside {
            set.cone_penalty = !inside;
            ok = false;
        }
        Some(ok)
    }
}
