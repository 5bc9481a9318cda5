//! Active-set Newton for a QP that differs from the last one solved by one SQP
//! step: the thrust bounds active at the last solution are held as equalities
//! (their columns eliminated from B), the terminal cone is taken in one of its
//! three regimes ([`Cone`]), and the equality-constrained QP is solved by
//! Riccati passes. The result is accepted only if it meets the QP's optimality
//! conditions (free thrusts inside their box, the held ones' multipliers of the
//! right sign, velocity box inactive, the cone's regime consistent); the set is
//! corrected a few times, else the caller runs the interior point.

use super::cache::RiccatiCache;
use super::{Mat8, Mat86};
use crate::model::State;
use crate::nmpc::qp::{QpData, VEL};
use crate::thrusters::Thrust;

/// The terminal cone `|e| <= r + s`, `e = W (c - x_N)`, with its slack's cost
/// `l1 s + l2 s^2`, held in one regime.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cone {
    /// Strictly inside: multiplier zero, no terminal term.
    Inactive,
    /// On the boundary with a zero slack: `|e| = r` held as an equality (an
    /// SQP step on it, `x_N` affine in its multiplier), `mult` the multiplier
    /// of the last step; a solution needs `0 <= mult <= l1`.
    Boundary { mult: f64 },
    /// Outside, slack `s = |e| - r > 0`: the smooth cost `l1 s + l2 s^2`,
    /// Newton on its exact Hessian.
    Penalty,
}

/// Which inequalities are held active.
#[derive(Debug, Clone)]
pub struct ActiveSet {
    /// Per stage and thruster: 1 at the upper bound, -1 at the lower, 0 free.
    pub thrust: Vec<[i8; 6]>,
    /// The terminal cone's regime (on the boundary with its last multiplier).
    pub cone: Cone,
    /// Whether the set describes a solution (the last solve's).
    pub ready: bool,
    /// Scratch: B with the held columns zeroed, and its column masks.
    b_free: Vec<Mat86>,
    mask_b_free: Vec<[u8; 6]>,
    /// Scratch, cone on its boundary: the step with the cone's multiplier zero
    /// (thrust, states, dynamics multipliers), kept while a second Riccati
    /// pass gives the step per unit multiplier.
    step_u: Vec<Thrust>,
    step_x: Vec<State>,
    step_y: Vec<State>,
}

impl ActiveSet {
    /// Everything free, the cone inactive: the set of an unconstrained solution.
    pub fn clear(&mut self) {
        self.thrust.iter_mut().for_each(|t| *t = [0; 6]);
        self.cone = Cone::Inactive;
    }

    pub fn new(n: usize) -> Self {
        Self {
            thrust: vec![[0; 6]; n],
            cone: Cone::Inactive,
            ready: false,
            b_free: vec![Mat86::zeros(); n],
            mask_b_free: vec![[0; 6]; n],
            step_u: vec![Thrust::zeros(); n],
            step_x: vec![State::zeros(); n + 1],
            step_y: vec![State::zeros(); n],
        }
    }
}

/// Newton steps per set (the cone's penalty and boundary regimes converge in
/// 2-4 from the last solution), and sets tried per solve (the first and up to
/// three corrections).
const MAX_NEWTON: usize = 8;
const MAX_SETS: usize = 4;

/// `|e|`, its gradient in `x_N` (`-W e / |e|`) and the Hessian of `|e|`
/// (`W (I - e e' / |e|^2) W / |e|`) at `xn`; `None` at `e = 0` (or not finite),
/// where the norm has no gradient.
fn cone_norm(d: &QpData, xn: &State) -> Option<(f64, State, Mat8)> {
    let w = &d.term_scale;
    let e = d.terminal_error(xn);
    let ne = e.norm();
    if !(ne > 0.0 && ne.is_finite()) {
        return None;
    }
    let eh = e / ne;
    let wm = Mat8::from_diagonal(w);
    let hess = wm * (Mat8::identity() - eh * eh.transpose()) * wm / ne;
    Some((ne, -w.component_mul(&eh), hess))
}

impl RiccatiCache {
    /// The active set of the interior-point solution in `pt`: a bound is active
    /// where its multiplier exceeds its slack (a warm `reset_point` keeps both); the
    /// cone on its boundary where its multiplier exceeds its slack with the
    /// terminal slack zero, starting from that multiplier. False where a
    /// velocity row is active: the Newton here does not model the box.
    pub fn guess_active_set(&self, set: &mut ActiveSet) -> bool {
        self.guess_active_set_at(set, self.pt.st > 1e-9)
    }

    /// As [`RiccatiCache::guess_active_set`], from an iterate the interior
    /// point has not finished (the crossover): every slack is still positive
    /// there, so the terminal slack counts as positive where it exceeds its
    /// sign row's multiplier taken relative to that one's scale `l1` (the
    /// multiplier is `l1` with the slack zero and the cone inactive, and tends
    /// to zero with the slack positive).
    pub fn guess_active_set_midway(&self, d: &QpData, set: &mut ActiveSet) -> bool {
        let pt = &self.pt;
        self.guess_active_set_at(set, pt.st0 * d.term_l1.max(1.0) > pt.zt0)
    }

    /// The thrust and cone guesses of both, the terminal slack's sign given.
    fn guess_active_set_at(&self, set: &mut ActiveSet, slack_positive: bool) -> bool {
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
        // zc[0] is the multiplier of |e| <= r + s (with the slack's, l1).
        set.cone = if slack_positive {
            Cone::Penalty
        } else if pt.zc[0] > pt.sc[0] {
            Cone::Boundary { mult: pt.zc[0] }
        } else {
            Cone::Inactive
        };
        true
    }

    /// The set a first QP suggests: a thrust held where the linearisation
    /// point is within `margin` (in units of `u_scale`) of its bound (a plan's
    /// thrust is clipped to the bound where the QP's step overshoots it, and
    /// ends within about the QP tolerance inside it where the interior point
    /// holds it there), the cone inactive. With nothing held the first set is
    /// the unconstrained QP, whose violated bounds the corrections then hold
    /// (trying only where something is held, and the interior point
    /// otherwise, left 4 of 2000 periodic-MPC solves at N = 100 over 2 ms
    /// instead of none). (Guessing the cone from the warm start's
    /// terminal error was measured worse: at N = 100 the warm start lies
    /// outside the terminal set and the solution inside, and no try with the
    /// penalty regime verified.)
    pub fn guess_held_thrusts(&self, set: &mut ActiveSet, margin: f64) {
        for k in 0..self.n {
            for i in 0..6 {
                set.thrust[k][i] = if self.u_ub[k][i] <= margin {
                    1
                } else if self.u_lb[k][i] >= -margin {
                    -1
                } else {
                    0
                };
            }
        }
        set.cone = Cone::Inactive;
    }

    /// Solve `d` on `set` from zero deltas (x_0 = dx0), or with `from_point`
    /// from the primal point in `pt` (the crossover's unfinished interior
    /// point: from there the penalty regime's Newton settles in a few steps,
    /// where from zero it took more than its 8 in 202 of 259 failed crossovers
    /// over the Case I ETQMPC run): `Some(factorisations)` with the solution in
    /// `pt` (primal, dynamics multipliers, slacks) and `set` then the
    /// solution's; `None` leaves `pt`'s primal and multipliers unspecified
    /// (the caller restarts cold, or restores the point it kept).
    pub fn solve_active_set(
        &mut self,
        d: &QpData,
        set: &mut ActiveSet,
        from_point: bool,
    ) -> Option<u32> {
        let mut factorisations = 0;
        for _ in 0..MAX_SETS {
            if !self.newton_on_set(d, set, &mut factorisations, from_point)? {
                return None;
            }
            if self.correct_set(d, set)? {
                // Optimal on this set.
                self.pt.st = if set.cone == Cone::Penalty {
                    d.terminal_error(&self.pt.x[self.n]).norm() - d.term_radius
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
    /// in `f`, from zero deltas or (`from_point`) from `pt`'s primal point:
    /// `Some(true)` converged, `Some(false)` not in 8 steps, `None` a
    /// factor not positive definite, a non-finite step or the cone's norm
    /// without a gradient. A penalty step that ends inside the cone goes on
    /// with the cone on its boundary (multiplier l1, where the regimes meet).
    fn newton_on_set(
        &mut self,
        d: &QpData,
        set: &mut ActiveSet,
        f: &mut u32,
        from_point: bool,
    ) -> Option<bool> {
        let n = self.n;
        if !from_point {
            // Start from zero deltas.
            self.pt.x.iter_mut().for_each(|v| v.fill(0.0));
            self.pt.x[0] = d.dx0;
            self.pt.u.iter_mut().for_each(|v| v.fill(0.0));
        }
        for k in 0..n {
            set.b_free[k] = self.b[k];
            set.mask_b_free[k] = self.mask_b[k];
            for i in 0..6 {
                if set.thrust[k][i] != 0 {
                    set.b_free[k].column_mut(i).fill(0.0);
                    set.mask_b_free[k][i] = 0;
                }
            }
        }
        // The states' Hessian is the data's on every step (no state row is held).
        self.q_red.copy_from_slice(&d.q_diag);
        for _ in 0..MAX_NEWTON {
            self.held_stage_terms(d, set);
            let xn = self.pt.x[n];
            let mut pn = Mat8::from_diagonal(&d.q_diag[n]);
            let mut gn = d.q_diag[n].component_mul(&xn) + d.q_lin[n];
            // On the boundary: the norm's gradient and the gap |e| - r (finite:
            // `cone_norm` checked the norm).
            let mut boundary = None;
            if set.cone != Cone::Inactive {
                let (ne, g, hess) = cone_norm(d, &xn)?;
                let s = ne - d.term_radius;
                if set.cone == Cone::Penalty && s <= 0.0 {
                    set.cone = Cone::Boundary { mult: d.term_l1 };
                }
                match set.cone {
                    Cone::Penalty => {
                        let z = d.term_l1 + 2.0 * d.term_l2 * s;
                        gn += g * z;
                        pn += hess * z + g * g.transpose() * (2.0 * d.term_l2);
                    }
                    Cone::Boundary { mult } => {
                        // The Lagrangian's Hessian at the last multiplier.
                        pn += hess * mult.max(0.0);
                        boundary = Some((g, s));
                    }
                    Cone::Inactive => {}
                }
            }
            self.p_mat[n] = pn;
            self.p_vec[n] = gn;
            std::mem::swap(&mut self.b, &mut set.b_free);
            std::mem::swap(&mut self.mask_b, &mut set.mask_b_free);
            // The matrices unchanged since this set's last factorisation (cone
            // inactive, so `P_N` is the weight's): the factors are still those.
            let reuse = d.jacobians_kept
                && set.cone == Cone::Inactive
                && self.factored_on_set
                && self.factored_held == set.thrust;
            let ok = reuse || self.factor(d);
            if ok && !reuse && set.cone == Cone::Inactive {
                self.factored_on_set = true;
                self.factored_held.copy_from_slice(&set.thrust);
            }
            if ok {
                self.riccati_pass(d);
                if let Some((g, gap)) = boundary {
                    self.boundary_step(d, set, &g, gap);
                }
            }
            std::mem::swap(&mut self.b, &mut set.b_free);
            std::mem::swap(&mut self.mask_b, &mut set.mask_b_free);
            *f += u32::from(!reuse);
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
            // penalty or boundary, until the Newton step is at rounding.
            if set.cone == Cone::Inactive || size <= 1e-12 * (1.0 + self.norm_h) {
                return Some(true);
            }
        }
        Some(false)
    }

    /// The stage terms of one Newton step on `set` at `pt`: reduced thrust
    /// Hessians and gradients (a held thrust's step `bound - u_i` through a
    /// unit Hessian, moved into the dynamics' offset) and the states' gradients.
    fn held_stage_terms(&mut self, d: &QpData, set: &ActiveSet) {
        let n = self.n;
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
    }

    /// With the cone on its boundary, after the pass of one Newton step (its
    /// direction in `dir`, the cone's multiplier taken as zero): the step is
    /// affine in the multiplier `nu` (terminal gradient `+ nu g`, `g` the
    /// norm's gradient), so a second pass on the same factors with `g` alone
    /// gives the step per unit `nu`, and `nu` is chosen so that the step meets
    /// the linearised equality `gap + g' dx_N = 0`. Leaves the combined step in
    /// `dir` and `nu` in `set.cone` (non-finite where `g' dx_N(g) = 0`; the
    /// caller's finiteness check of the step catches it).
    fn boundary_step(&mut self, d: &QpData, set: &mut ActiveSet, g: &State, gap: f64) {
        let n = self.n;
        set.step_u.copy_from_slice(&self.dir.u);
        set.step_x.copy_from_slice(&self.dir.x);
        set.step_y.copy_from_slice(&self.dir.y);
        self.g_u.iter_mut().for_each(|v| v.fill(0.0));
        self.g_x.iter_mut().for_each(|v| v.fill(0.0));
        self.res.y.iter_mut().for_each(|v| v.fill(0.0));
        self.p_vec[n] = *g;
        self.riccati_pass(d);
        let nu = -(gap + g.dot(&set.step_x[n])) / g.dot(&self.dir.x[n]);
        for k in 0..n {
            self.dir.u[k] = set.step_u[k] + self.dir.u[k] * nu;
            self.dir.x[k + 1] = set.step_x[k + 1] + self.dir.x[k + 1] * nu;
            self.dir.y[k] = set.step_y[k] + self.dir.y[k] * nu;
        }
        set.cone = Cone::Boundary { mult: nu };
    }

    /// Check the optimality conditions at `pt` on `set`; true if they hold,
    /// else the set is corrected (violated bounds held, wrong-signed ones
    /// freed, the cone moved to the regime its position or multiplier calls
    /// for) and false returned; `None` where the velocity box would bind (not
    /// modelled here).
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
        // The cone's multiplier is in the cost's units; its range [0, l1]
        // with the same relative room as the thrusts'.
        let ne = d.terminal_error(&pt.x[n]).norm();
        let (r, l1) = (d.term_radius, d.term_l1);
        let moved = match set.cone {
            Cone::Inactive if ne > r * (1.0 + tol) => Cone::Boundary { mult: 0.0 },
            Cone::Penalty if ne <= r => Cone::Boundary { mult: l1 },
            Cone::Boundary { mult } if mult < -tol * (1.0 + mult.abs()) => Cone::Inactive,
            Cone::Boundary { mult } if mult > l1 + tol * (1.0 + l1) => Cone::Penalty,
            held => held,
        };
        if moved != set.cone {
            set.cone = moved;
            ok = false;
        }
        Some(ok)
    }
}
