//! Active-set Newton for a QP that differs from the last one solved by one SQP
//! step: the thrust bounds active at the last solution are held as equalities
//! (their columns eliminated from B), each velocity-box row and the terminal
//! cone are taken in one of their three regimes (inside; on the bound with a
//! zero slack, an equality of `equalities`; beyond it, the slack's smooth
//! cost), and the equality-constrained QP is solved by Riccati passes. The
//! result is accepted only if it meets the QP's optimality conditions (free
//! thrusts inside their box, the held ones' multipliers of the right sign,
//! each row's and the cone's regime consistent with its value or multiplier);
//! the set is corrected a few times, else the caller runs the interior point.

use super::cache::RiccatiCache;
use super::equalities::{Equalities, Equality, Held, MAX_EQUALITIES};
use super::{Mat8, Mat86, Vec12};
use crate::model::State;
use crate::nmpc::qp::{QpData, Velocity, VEL};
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
    /// Per stage k = 1..=N (at k - 1) and velocity component: 0 inside the
    /// box, 1 / -1 on the upper / lower bound with a zero slack (a solution
    /// needs its multiplier in `[0, box_l1]`), 2 / -2 beyond it (slack
    /// positive).
    pub vel: Vec<[i8; 4]>,
    /// The terminal cone's regime (on the boundary with its last multiplier).
    pub cone: Cone,
    /// Whether the set describes a solution (the last solve's).
    pub ready: bool,
    /// The multipliers of the velocity rows on their bound, of the last step.
    vel_mult: Vec<Velocity>,
    /// Scratch: B with the held columns zeroed, and its column masks.
    b_free: Vec<Mat86>,
    mask_b_free: Vec<[u8; 6]>,
    /// Scratch: the rows held as equalities in a step.
    eq: Equalities,
}

impl ActiveSet {
    /// Everything free, the cone inactive: the set of an unconstrained solution.
    pub fn clear(&mut self) {
        self.thrust.iter_mut().for_each(|t| *t = [0; 6]);
        self.vel.iter_mut().for_each(|v| *v = [0; 4]);
        self.cone = Cone::Inactive;
    }

    /// Whether the set holds thrust bounds alone (no velocity row, cone inactive).
    pub fn on_thrust_bounds(&self) -> bool {
        self.cone == Cone::Inactive && self.vel.iter().all(|v| *v == [0; 4])
    }

    pub fn new(n: usize) -> Self {
        Self {
            thrust: vec![[0; 6]; n],
            vel: vec![[0; 4]; n],
            cone: Cone::Inactive,
            ready: false,
            vel_mult: vec![Velocity::zeros(); n],
            b_free: vec![Mat86::zeros(); n],
            mask_b_free: vec![[0; 6]; n],
            eq: Equalities::new(n),
        }
    }
}

/// A velocity row's excess over its bound, `v - v_ub` for `held` > 0 and
/// `v_lb - v` for `held` < 0, and the sign of its gradient in `v`.
fn excess(d: &QpData, j: usize, c: usize, v: f64, held: i8) -> (f64, f64) {
    if held > 0 {
        (v - d.v_ub[j][c], 1.0)
    } else {
        (d.v_lb[j][c] - v, -1.0)
    }
}

/// Which of a group's two bound rows `upper`, `lower` is active at an
/// interior point (its multiplier above its slack): 1, -1, or 0 for neither.
fn active_side(s: &Vec12, z: &Vec12, upper: usize, lower: usize) -> i8 {
    if z[upper] > s[upper] {
        1
    } else if z[lower] > s[lower] {
        -1
    } else {
        0
    }
}

/// Newton steps per set (the cone's penalty and boundary regimes converge in
/// 2-4 from the last solution), and sets tried per solve (the first and up to
/// three corrections).
const MAX_NEWTON: usize = 8;
const MAX_SETS: usize = 4;

/// A Newton step on a set with the cone's penalty or boundary is at rounding
/// below `1e-12 (1 + |h|)`, or (a stall) below `STALL (1 + |h|)` and no less
/// than half the step before it: Newton's convergence is quadratic, so a step
/// that stops shrinking is at the floor the pass's rounding sets. With many
/// rows held that floor is above 1e-12 (measured on the random saturated and
/// box-violated QPs of `tests/riccati_qp.rs`: steps 8.7e-5, then 4.3e-11,
/// 1.9e-10, 4.9e-11 ... against a stop of 2.3e-11, 23 velocity rows and the
/// cone's penalty). The set's optimality conditions are checked after it
/// either way (`correct_set`, 1e-9).
const STALL: f64 = 1e-8;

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

impl ActiveSet {
    /// The multipliers of the rows of the last equality step, handed to the
    /// cone's regime and the velocity rows they belong to.
    fn take_multipliers(&mut self) {
        for (row, nu) in self.eq.rows.iter().zip(&self.eq.mult) {
            match row.held {
                Held::Cone => self.cone = Cone::Boundary { mult: *nu },
                Held::Velocity { stage, comp } => self.vel_mult[stage - 1][comp] = *nu,
            }
        }
    }
}

impl RiccatiCache {
    /// The active set of the interior-point solution in `pt`: a bound is active
    /// where its multiplier exceeds its slack (a warm `reset_point` keeps both); the
    /// cone on its boundary where its multiplier exceeds its slack with the
    /// terminal slack zero, starting from that multiplier, and a velocity row
    /// likewise. False where more rows are on their bounds than the Newton
    /// holds ([`MAX_EQUALITIES`]).
    pub fn guess_active_set(&self, set: &mut ActiveSet) -> bool {
        let pt = &self.pt;
        self.guess_active_set_at(set, pt.st > 1e-9, |j, c| pt.sv[j][c] > 1e-9)
    }

    /// As [`RiccatiCache::guess_active_set`], from an iterate the interior
    /// point has not finished (the crossover): every slack is still positive
    /// there, so the terminal slack counts as positive where it exceeds its
    /// sign row's multiplier taken relative to that one's scale `l1` (the
    /// multiplier is `l1` with the slack zero and the cone inactive, and tends
    /// to zero with the slack positive), and a velocity slack likewise.
    pub fn guess_active_set_midway(&self, d: &QpData, set: &mut ActiveSet) -> bool {
        let pt = &self.pt;
        let box_l1 = d.box_l1.max(1.0);
        self.guess_active_set_at(set, pt.st0 * d.term_l1.max(1.0) > pt.zt0, |j, c| {
            pt.sv[j][c] * box_l1 > pt.zb[j][8 + c]
        })
    }

    /// The guesses of both, the terminal slack's sign and the velocity slacks'
    /// (stage index, component) given.
    fn guess_active_set_at(
        &self,
        set: &mut ActiveSet,
        slack_positive: bool,
        box_slack_positive: impl Fn(usize, usize) -> bool,
    ) -> bool {
        let pt = &self.pt;
        let mut rows = 0;
        for k in 0..self.n {
            for i in 0..6 {
                set.thrust[k][i] = active_side(&pt.su[k], &pt.zu[k], i, 6 + i);
            }
            for c in 0..4 {
                let side = active_side(&pt.sb[k], &pt.zb[k], c, 4 + c);
                set.vel[k][c] = if side != 0 && box_slack_positive(k, c) {
                    2 * side
                } else {
                    side
                };
                rows += usize::from(side != 0 && set.vel[k][c] == side);
            }
        }
        if rows >= MAX_EQUALITIES {
            return false;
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
        set.vel.iter_mut().for_each(|v| *v = [0; 4]);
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
            if self.correct_set(d, set) {
                // Optimal on this set.
                self.pt.st = if set.cone == Cone::Penalty {
                    d.terminal_error(&self.pt.x[self.n]).norm() - d.term_radius
                } else {
                    0.0
                };
                // The velocity slacks: the excess of the rows beyond their bound.
                for (j, held) in set.vel.iter().enumerate() {
                    for (c, h) in held.iter().enumerate() {
                        self.pt.sv[j][c] = if h.abs() == 2 {
                            let v = self.pt.x[j + 1][VEL + c];
                            excess(d, j, c, v, *h).0.max(0.0)
                        } else {
                            0.0
                        };
                    }
                }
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
        // The states' Hessian: the data's, with the slack's curvature `2 l2`
        // on each velocity row beyond its bound (the terminal stage's in `P_N`
        // below). Without such a row the factors depend on the thrust set alone.
        self.q_red.copy_from_slice(&d.q_diag);
        let smooth = set.vel.iter().flatten().all(|h| h.abs() != 2);
        for k in 1..n {
            for c in 0..4 {
                if set.vel[k - 1][c].abs() == 2 {
                    self.q_red[k][VEL + c] += 2.0 * d.box_l2;
                }
            }
        }
        let mut last = f64::INFINITY;
        for _ in 0..MAX_NEWTON {
            self.held_stage_terms(d, set);
            let xn = self.pt.x[n];
            let mut pn = Mat8::from_diagonal(&d.q_diag[n]);
            let mut gn = d.q_diag[n].component_mul(&xn) + d.q_lin[n];
            set.eq.rows.clear();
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
                        // The Lagrangian's Hessian at the last multiplier; the
                        // row is the norm's gradient and the gap |e| - r
                        // (finite: `cone_norm` checked the norm).
                        pn += hess * mult.max(0.0);
                        set.eq.push(Equality {
                            held: Held::Cone,
                            a: g,
                            gap: s,
                        });
                    }
                    Cone::Inactive => {}
                }
            }
            if !self.velocity_rows(d, set, &mut pn, &mut gn) {
                return None;
            }
            self.p_mat[n] = pn;
            self.p_vec[n] = gn;
            std::mem::swap(&mut self.b, &mut set.b_free);
            std::mem::swap(&mut self.mask_b, &mut set.mask_b_free);
            // The matrices unchanged since this set's last factorisation (cone
            // inactive, so `P_N` is the weight's): the factors are still those.
            let reuse = d.jacobians_kept
                && set.cone == Cone::Inactive
                && smooth
                && self.factored_on_set
                && self.factored_held == set.thrust;
            let mut ok = reuse || self.factor(d);
            if ok && !reuse && set.cone == Cone::Inactive && smooth {
                self.factored_on_set = true;
                self.factored_held.copy_from_slice(&set.thrust);
            }
            if ok {
                self.riccati_pass(d);
                if !set.eq.rows.is_empty() {
                    ok = self.equality_step(d, &mut set.eq);
                    set.take_multipliers();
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
            let scale = 1.0 + self.norm_h;
            let stalled = size <= STALL * scale && size >= 0.5 * last;
            if set.cone == Cone::Inactive || size <= 1e-12 * scale || stalled {
                return Some(true);
            }
            last = size;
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

    /// The velocity rows of `set` at `pt` into one Newton step's terms: a row
    /// beyond its bound adds its slack's gradient `l1 + 2 l2 t` to its state's
    /// (and on the terminal stage its curvature to `pn`), a row on its bound
    /// is an equality. False where more rows are held than [`MAX_EQUALITIES`].
    fn velocity_rows(
        &mut self,
        d: &QpData,
        set: &mut ActiveSet,
        pn: &mut Mat8,
        gn: &mut State,
    ) -> bool {
        let n = self.n;
        for k in 1..=n {
            for c in 0..4 {
                let held = set.vel[k - 1][c];
                if held == 0 {
                    continue;
                }
                let (t, sign) = excess(d, k - 1, c, self.pt.x[k][VEL + c], held);
                if held.abs() == 2 {
                    let grad = sign * (d.box_l1 + 2.0 * d.box_l2 * t);
                    if k == n {
                        gn[VEL + c] += grad;
                        pn[(VEL + c, VEL + c)] += 2.0 * d.box_l2;
                    } else {
                        self.g_x[k][VEL + c] += grad;
                    }
                    continue;
                }
                let mut a = State::zeros();
                a[VEL + c] = sign;
                let row = Equality {
                    held: Held::Velocity { stage: k, comp: c },
                    a,
                    gap: t,
                };
                if !set.eq.push(row) {
                    return false;
                }
            }
        }
        true
    }

    /// Check the optimality conditions at `pt` on `set`; true if they hold,
    /// else the set is corrected (violated bounds held, wrong-signed ones
    /// freed, each velocity row and the cone moved to the regime its value or
    /// multiplier calls for; a row held on its bound that is not on it, left
    /// out of the step as dependent, by its value) and false returned.
    fn correct_set(&self, d: &QpData, set: &mut ActiveSet) -> bool {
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
            // The velocity rows (m/s and rad/s, O(1)), their multipliers in
            // the cost's units, with the same relative room.
            let l1 = d.box_l1;
            for c in 0..4 {
                let v = pt.x[k + 1][VEL + c];
                let held = set.vel[k][c];
                let room = tol * (1.0 + d.v_ub[k][c].abs().max(d.v_lb[k][c].abs()));
                let moved = match held {
                    0 if v > d.v_ub[k][c] + room => 1,
                    0 if v < d.v_lb[k][c] - room => -1,
                    1 | -1 => {
                        let t = excess(d, k, c, v, held).0;
                        let mult = set.vel_mult[k][c];
                        // Off its bound (left out as dependent) by its value,
                        // else by its multiplier's range.
                        if t > room || (t >= -room && mult > l1 + tol * (1.0 + l1)) {
                            2 * held
                        } else if t < -room || mult < -tol * (1.0 + mult.abs()) {
                            0
                        } else {
                            held
                        }
                    }
                    2 | -2 if excess(d, k, c, v, held).0 <= 0.0 => held / 2,
                    _ => held,
                };
                if moved != held {
                    set.vel[k][c] = moved;
                    ok = false;
                }
            }
        }
        // The cone's multiplier is in the cost's units; its range [0, l1]
        // with the same relative room as the thrusts'.
        let ne = d.terminal_error(&pt.x[n]).norm();
        let (r, l1) = (d.term_radius, d.term_l1);
        // On the boundary but off it: left out of the step as dependent.
        let off = tol * (1.0 + r);
        let moved = match set.cone {
            Cone::Inactive if ne > r * (1.0 + tol) => Cone::Boundary { mult: 0.0 },
            Cone::Penalty if ne <= r => Cone::Boundary { mult: l1 },
            Cone::Boundary { .. } if ne > r + off => Cone::Penalty,
            Cone::Boundary { .. } if ne < r - off => Cone::Inactive,
            Cone::Boundary { mult } if mult < -tol * (1.0 + mult.abs()) => Cone::Inactive,
            Cone::Boundary { mult } if mult > l1 + tol * (1.0 + l1) => Cone::Penalty,
            held => held,
        };
        if moved != set.cone {
            set.cone = moved;
            ok = false;
        }
        ok
    }
}
