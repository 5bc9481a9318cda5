//! One interior-point step's pieces, each O(N): KKT residuals, scaling, the
//! condensing of every inequality (and slack) into the stage Hessians, the
//! Riccati factorisation and solve of the Newton system, the step to the
//! boundary and the update.
//!
//! Newton system of `min f(z) s.t. E z = b, G z + s = h, s in K` at a point with
//! NT scaling W (`lambda = W z = W^-1 s`), linearised complementarity
//! `lambda o (W dz + W^-1 ds) = r_c`, `xi = lambda \ r_c`:
//!
//! ```text
//! (H + G' W^-2 G) d + E' dy = -(r_x + G' rho),  E d = -r_y,
//! rho = W^-2 (r_z + W xi),  dz = W^-2 G d + rho,  ds = -r_z - G d.
//! ```
//!
//! Every row of G touches one stage only, so `G' W^-2 G` is block diagonal: the
//! box rows add to the diagonal of the stage Hessians, each velocity slack is
//! eliminated from its 2x2 block with its velocity, and the cone adds a dense
//! 9x9 block over `(dx_N, st)` from which `st` is eliminated, leaving a dense
//! terminal cost-to-go. What remains is an equality-constrained LQR, solved by a
//! Riccati recursion.

// Index loops over parallel stage arrays read closer to the maths than zipped iterators.
#![allow(clippy::needless_range_loop)]

use super::cache::{Point, RiccatiCache};
use super::{matvec, soc, stage, Mat9, Vec12, Vec9};
use crate::model::State;
use crate::nmpc::qp::{QpData, VEL};
use crate::thrusters::Thrust;

/// Which complementarity right-hand side the Newton system carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rhs {
    /// The start-point solve: identity scaling, no complementarity term.
    Init,
    /// Mehrotra's predictor (`r_c = -lambda o lambda`).
    Affine,
    /// The combined step with centring `sigma mu`.
    Combined(f64),
    /// Iterative refinement: `res` holds the residuals of the Newton equations
    /// at the computed direction; complementarity is exact (`xi = 0`).
    Refine,
}

fn head6(v: &Vec12) -> Thrust {
    v.fixed_rows::<6>(0).into_owned()
}

fn tail6(v: &Vec12) -> Thrust {
    v.fixed_rows::<6>(6).into_owned()
}

impl RiccatiCache {
    /// KKT residuals at the current point, into `res`.
    pub fn residuals(&mut self, d: &QpData) {
        let mut res = std::mem::take(&mut self.res);
        self.residuals_at(d, &self.pt, &mut res);
        self.res = res;
    }

    /// KKT residuals at `pt` (affine in `pt`).
    fn residuals_at(&self, d: &QpData, pt: &Point, res: &mut Point) {
        let n = self.n;
        for k in 0..n {
            let u = &pt.u[k];
            res.u[k] = self.r_diag[k].component_mul(u) + self.r_lin[k]
                - matvec::tr_mul8(&self.b[k], &pt.y[k])
                + head6(&pt.zu[k])
                - tail6(&pt.zu[k]);
            res.y[k] =
                pt.x[k + 1] - matvec::mul(&d.a[k], &pt.x[k]) - matvec::mul(&self.b[k], u) - d.c[k];
            let su = &pt.su[k];
            for i in 0..6 {
                res.su[k][i] = u[i] + su[i] - self.u_ub[k][i];
                res.su[k][6 + i] = -u[i] + su[6 + i] + self.u_lb[k][i];
            }
        }
        for k in 1..=n {
            let x = &pt.x[k];
            let mut rx = d.q_diag[k].component_mul(x) + d.q_lin[k] + pt.y[k - 1];
            if k < n {
                rx -= matvec::tr_mul8(&d.a[k], &pt.y[k]);
            }
            let j = k - 1;
            let (sv, zb, sb) = (&pt.sv[j], &pt.zb[j], &pt.sb[j]);
            for c in 0..4 {
                let v = x[VEL + c];
                rx[VEL + c] += zb[c] - zb[4 + c];
                res.sv[j][c] = 2.0 * d.box_l2 * sv[c] + d.box_l1 - zb[c] - zb[4 + c] - zb[8 + c];
                res.sb[j][c] = v - sv[c] + sb[c] - d.v_ub[j][c];
                res.sb[j][4 + c] = -v - sv[c] + sb[4 + c] + d.v_lb[j][c];
                res.sb[j][8 + c] = -sv[c] + sb[8 + c];
            }
            if k == n {
                for i in 0..8 {
                    rx[i] += d.term_scale[i] * pt.zc[1 + i];
                }
            }
            res.x[k] = rx;
        }
        res.st = 2.0 * d.term_l2 * pt.st + d.term_l1 - pt.zt0 - pt.zc[0];
        res.st0 = -pt.st + pt.st0;
        res.sc[0] = -pt.st + pt.sc[0] - d.term_radius;
        for i in 0..8 {
            res.sc[1 + i] = d.term_scale[i] * (pt.x[n][i] - d.term_center[i]) + pt.sc[1 + i];
        }
    }

    /// `(primal, dual)` residuals, infinity norms relative to the data: rows
    /// to `1 + |h|`, stationarity of states and thrust to `1 + |gradient|`, of
    /// the slacks to `1 + l1` (their penalties dwarf the tracking gradient).
    pub fn residual_norms(&self, d: &QpData) -> (f64, f64) {
        let r = &self.res;
        let mut p = r.sc.amax().max(r.st0.abs());
        let mut dl = 0.0_f64;
        let mut ds = r.st.abs() / (1.0 + d.term_l1);
        for k in 0..self.n {
            p = p.max(r.y[k].amax()).max(r.su[k].amax()).max(r.sb[k].amax());
            dl = dl.max(r.u[k].amax()).max(r.x[k + 1].amax());
            ds = ds.max(r.sv[k].amax() / (1.0 + d.box_l1));
        }
        (p / (1.0 + self.norm_h), (dl / (1.0 + self.norm_q)).max(ds))
    }

    /// `s' z` over every cone and the cones' degree.
    pub fn gap(&self) -> (f64, usize) {
        let pt = &self.pt;
        let mut g = pt.st0 * pt.zt0 + pt.sc.dot(&pt.zc);
        for k in 0..self.n {
            g += pt.su[k].dot(&pt.zu[k]) + pt.sb[k].dot(&pt.zb[k]);
        }
        (g, 24 * self.n + 2)
    }

    /// The QP objective at the current point (thrust in scaled units).
    pub fn objective(&self, d: &QpData) -> f64 {
        let pt = &self.pt;
        let mut j = d.term_l1 * pt.st + d.term_l2 * pt.st * pt.st;
        for k in 0..=self.n {
            let x = &pt.x[k];
            j += 0.5 * x.dot(&d.q_diag[k].component_mul(x)) + d.q_lin[k].dot(x);
        }
        for k in 0..self.n {
            let u = &pt.u[k];
            j += 0.5 * u.dot(&self.r_diag[k].component_mul(u)) + self.r_lin[k].dot(u);
            j += pt.sv[k]
                .iter()
                .map(|s| d.box_l1 * s + d.box_l2 * s * s)
                .sum::<f64>();
        }
        j
    }

    /// NT scaling of the cone at the current point; false if any `s`, `z` left
    /// the interior or is not finite.
    pub fn scale(&mut self) -> bool {
        let pt = &self.pt;
        // Over slices and without early exits: with nalgebra's matrix iterators
        // and a branch per entry, `scale` was 5.2 % of the instructions of the
        // Case I ETQMPC run, 3.1 % so (callgrind; the rest is `w_inv * w_inv`).
        let pos = |v: &Vec12| {
            v.as_slice()
                .iter()
                .fold(true, |ok, x| ok & (*x > 0.0) & x.is_finite())
        };
        let inside = (0..self.n).fold(pt.st0 > 0.0 && pt.zt0 > 0.0, |ok, k| {
            ok & pos(&pt.su[k]) & pos(&pt.zu[k]) & pos(&pt.sb[k]) & pos(&pt.zb[k])
        });
        let Some((w, w_inv)) = soc::nt_scaling(&pt.sc, &pt.zc) else {
            return false;
        };
        self.w = w;
        self.w_inv = w_inv;
        self.w_inv2 = w_inv * w_inv;
        self.lambda_c = w * pt.zc;
        inside && self.w_inv2.as_slice().iter().all(|v| v.is_finite())
    }

    /// Fold every inequality and slack into the stage Hessians (identity
    /// scaling for the start point) and leave the terminal cost-to-go in `P_N`.
    pub fn condense_hessian(&mut self, d: &QpData, identity: bool) {
        let n = self.n;
        let pt = &self.pt;
        let ratio = |z: &Vec12, s: &Vec12| {
            if identity {
                Vec12::from_element(1.0)
            } else {
                z.component_div(s)
            }
        };
        for k in 0..n {
            let du = ratio(&pt.zu[k], &pt.su[k]);
            self.r_red[k] = self.r_diag[k] + head6(&du) + tail6(&du);
        }
        for k in 1..=n {
            let j = k - 1;
            let db = ratio(&pt.zb[j], &pt.sb[j]);
            let mut q = d.q_diag[k];
            for c in 0..4 {
                let (dup, dlo, dnn) = (db[c], db[4 + c], db[8 + c]);
                let hvs = dlo - dup;
                let hss = 2.0 * d.box_l2 + dup + dlo + dnn;
                q[VEL + c] += dup + dlo - hvs * hvs / hss;
                self.h_vs[j][c] = hvs;
                self.h_ss[j][c] = hss;
            }
            self.q_red[k] = q;
        }
        let m = if identity {
            Mat9::identity()
        } else {
            self.w_inv2
        };
        let dt0 = if identity { 1.0 } else { pt.zt0 / pt.st0 };
        let sc = &d.term_scale;
        self.h_stst = 2.0 * d.term_l2 + dt0 + m[(0, 0)];
        for i in 0..8 {
            self.h_xst[i] = -sc[i] * m[(1 + i, 0)];
        }
        let pn = &mut self.p_mat[n];
        for i in 0..8 {
            for j in 0..8 {
                pn[(i, j)] =
                    sc[i] * m[(1 + i, 1 + j)] * sc[j] - self.h_xst[i] * self.h_xst[j] / self.h_stst;
            }
            pn[(i, i)] += self.q_red[n][i];
        }
        *pn = (*pn + pn.transpose()) * 0.5;
    }

    /// Backward Riccati recursion over the matrices: gains, cost-to-go and the
    /// Cholesky factors of `R + B' P B` (`stage`, bit for bit the dense
    /// recursion's numbers). False if one is not positive definite.
    pub fn factor(&mut self, d: &QpData) -> bool {
        self.factored_on_set = false;
        for k in (0..self.n).rev() {
            let (head, tail) = self.p_mat.split_at_mut(k + 1);
            let stage = stage::Stage {
                p: &tail[0],
                a: &d.a[k],
                b: &self.b[k],
                mask_a: &self.mask_a[k],
                mask_b: &self.mask_b[k],
                r: &self.r_red[k],
                q: &self.q_red[k],
            };
            let out = stage::Factors {
                chol: &mut self.chol[k],
                gain: &mut self.gain[k],
                gain_t: &mut self.gain_t[k],
                p: if k >= 1 { Some(&mut head[k]) } else { None },
            };
            if !stage.factor(out) {
                return false;
            }
        }
        true
    }

    /// The complementarity terms `rho` of every inequality group.
    pub fn set_rho(&mut self, rhs: Rhs) {
        let (pt, res, corr, rho) = (&self.pt, &self.res, &self.corr, &mut self.rho);
        let group = |s: &Vec12, z: &Vec12, rz: &Vec12, cr: &Vec12| -> Vec12 {
            match rhs {
                Rhs::Init => *rz,
                Rhs::Refine => z.component_div(s).component_mul(rz),
                Rhs::Affine => z.component_div(s).component_mul(rz) - z,
                Rhs::Combined(sm) => {
                    z.component_div(s).component_mul(rz) - z
                        + (Vec12::from_element(sm) - cr).component_div(s)
                }
            }
        };
        for k in 0..self.n {
            rho.su[k] = group(&pt.su[k], &pt.zu[k], &res.su[k], &corr.su[k]);
            rho.sb[k] = group(&pt.sb[k], &pt.zb[k], &res.sb[k], &corr.sb[k]);
        }
        let (s, z) = (pt.st0, pt.zt0);
        rho.st0 = match rhs {
            Rhs::Init => res.st0,
            Rhs::Refine => z / s * res.st0,
            Rhs::Affine => z / s * res.st0 - z,
            Rhs::Combined(sm) => z / s * res.st0 - z + (sm - corr.st0) / s,
        };
        rho.sc = match rhs {
            Rhs::Init => res.sc,
            Rhs::Refine => self.w_inv2 * res.sc,
            Rhs::Affine => self.w_inv2 * res.sc - pt.zc,
            Rhs::Combined(sm) => {
                let l = &self.lambda_c;
                let mut rc = -soc::jordan(l, l) - corr.sc;
                rc[0] += sm;
                self.w_inv2 * res.sc + self.w_inv * soc::jordan_solve(l, &rc)
            }
        };
    }

    /// Reduced gradients of the condensed stages (uses `rho`); the velocity
    /// slacks' own gradients are kept in `rho.sv` for the back-substitution.
    pub fn condense_gradient(&mut self, d: &QpData) {
        let n = self.n;
        let (res, rho) = (&self.res, &mut self.rho);
        for k in 0..n {
            self.g_u[k] = res.u[k] + head6(&rho.su[k]) - tail6(&rho.su[k]);
        }
        for k in 1..=n {
            let j = k - 1;
            let rb = &rho.sb[j];
            let mut g = res.x[k];
            for c in 0..4 {
                let gv = g[VEL + c] + rb[c] - rb[4 + c];
                let gs = res.sv[j][c] - rb[c] - rb[4 + c] - rb[8 + c];
                g[VEL + c] = gv - self.h_vs[j][c] * gs / self.h_ss[j][c];
                rho.sv[j][c] = gs;
            }
            self.g_x[k] = g;
        }
        let sc = &d.term_scale;
        self.g_st = res.st - rho.st0 - rho.sc[0];
        let mut gn = self.g_x[n];
        for i in 0..8 {
            gn[i] += sc[i] * rho.sc[1 + i];
        }
        self.p_vec[n] = gn - self.h_xst * (self.g_st / self.h_stst);
    }

    /// Riccati solve of the condensed Newton system (after `factor` and
    /// `condense_gradient`), then the back-substitution of the slacks and the
    /// inequality directions into `dir`.
    pub fn solve_newton(&mut self, d: &QpData, identity: bool) {
        self.riccati_pass(d);
        let n = self.n;
        let dir = &mut self.dir;
        for k in 1..=n {
            let j = k - 1;
            for c in 0..4 {
                let dv = dir.x[k][VEL + c];
                dir.sv[j][c] = -(self.rho.sv[j][c] + self.h_vs[j][c] * dv) / self.h_ss[j][c];
            }
        }
        dir.st = -(self.g_st + self.h_xst.dot(&dir.x[n])) / self.h_stst;
        self.inequality_directions(d, identity);
    }

    /// The LQR part of a Newton solve (after `factor`): the backward pass over the
    /// reduced gradients `g_u`, `g_x` (k < N) and `p_vec[N]` with the dynamics'
    /// residuals `res.y`, then the forward pass into `dir.x`, `dir.u`, `dir.y`.
    pub fn riccati_pass(&mut self, d: &QpData) {
        let n = self.n;
        for k in (0..n).rev() {
            let ct = -self.res.y[k];
            let pc = matvec::mul(&self.p_mat[k + 1], &ct) + self.p_vec[k + 1];
            let hu = self.g_u[k] + matvec::tr_mul8(&self.b[k], &pc);
            self.feedforward[k] = self.chol[k].solve_neg(&hu);
            if k >= 1 {
                self.p_vec[k] = self.g_x[k]
                    + matvec::tr_mul8(&d.a[k], &pc)
                    + matvec::tr_mul6(&self.gain_t[k], &hu);
            }
        }
        let dir = &mut self.dir;
        dir.x[0] = State::zeros();
        for k in 0..n {
            let du = matvec::mul(&self.gain[k], &dir.x[k]) + self.feedforward[k];
            let xn = matvec::mul(&d.a[k], &dir.x[k]) + matvec::mul(&self.b[k], &du) - self.res.y[k];
            dir.y[k] = -(matvec::mul(&self.p_mat[k + 1], &xn) + self.p_vec[k + 1]);
            dir.u[k] = du;
            dir.x[k + 1] = xn;
        }
    }

    /// `ds = -r_z - G d`, `dz = W^-2 G d + rho` for every group.
    fn inequality_directions(&mut self, d: &QpData, identity: bool) {
        let (pt, res, rho, dir) = (&self.pt, &self.res, &self.rho, &mut self.dir);
        let ratio = |z: &Vec12, s: &Vec12| {
            if identity {
                Vec12::from_element(1.0)
            } else {
                z.component_div(s)
            }
        };
        for k in 0..self.n {
            let mut gd = Vec12::zeros();
            for i in 0..6 {
                gd[i] = dir.u[k][i];
                gd[6 + i] = -dir.u[k][i];
            }
            dir.su[k] = -res.su[k] - gd;
            dir.zu[k] = ratio(&pt.zu[k], &pt.su[k]).component_mul(&gd) + rho.su[k];
            let (x, sv) = (&dir.x[k + 1], &dir.sv[k]);
            for c in 0..4 {
                gd[c] = x[VEL + c] - sv[c];
                gd[4 + c] = -x[VEL + c] - sv[c];
                gd[8 + c] = -sv[c];
            }
            dir.sb[k] = -res.sb[k] - gd;
            dir.zb[k] = ratio(&pt.zb[k], &pt.sb[k]).component_mul(&gd) + rho.sb[k];
        }
        let dt0 = if identity { 1.0 } else { pt.zt0 / pt.st0 };
        dir.st0 = -res.st0 + dir.st;
        dir.zt0 = -dt0 * dir.st + rho.st0;
        let mut gd = Vec9::zeros();
        gd[0] = -dir.st;
        for i in 0..8 {
            gd[1 + i] = d.term_scale[i] * dir.x[self.n][i];
        }
        dir.sc = -res.sc - gd;
        dir.zc = if identity { gd } else { self.w_inv2 * gd } + rho.sc;
    }

    /// One step of iterative refinement of the direction in `dir` against the
    /// unreduced Newton equations: their residuals at `dir` are the KKT residuals
    /// at `pt + dir` (the equations are affine), and the correction is solved
    /// with the same factorisation. It repairs what the condensing loses when
    /// `z / s` spans many orders of magnitude near the solution.
    pub fn refine(&mut self, d: &QpData) {
        let mut trial = std::mem::take(&mut self.trial);
        trial.assign_sum(&self.pt, &self.dir);
        let mut kres = std::mem::take(&mut self.kres);
        self.residuals_at(d, &trial, &mut kres);
        // Stationarity and linear rows only; the complementarity row of the
        // direction is exact by construction.
        std::mem::swap(&mut self.res, &mut kres);
        std::mem::swap(&mut self.dir, &mut trial);
        self.set_rho(Rhs::Refine);
        self.condense_gradient(d);
        self.solve_newton(d, false);
        self.dir.add_assign(&trial, 1.0);
        std::mem::swap(&mut self.res, &mut kres);
        self.kres = kres;
        self.trial = trial;
    }

    /// Largest step in `[0, cap]` keeping every `s + a ds`, `z + a dz` in its cone.
    pub fn max_step(&self, cap: f64) -> f64 {
        let (pt, dir) = (&self.pt, &self.dir);
        let ratio = |v: &[f64], dv: &[f64], t: f64| {
            v.iter()
                .zip(dv)
                .fold(t, |t, (x, dx)| if *dx < 0.0 { t.min(-x / dx) } else { t })
        };
        let mut t = cap;
        for k in 0..self.n {
            t = ratio(pt.su[k].as_slice(), dir.su[k].as_slice(), t);
            t = ratio(pt.zu[k].as_slice(), dir.zu[k].as_slice(), t);
            t = ratio(pt.sb[k].as_slice(), dir.sb[k].as_slice(), t);
            t = ratio(pt.zb[k].as_slice(), dir.zb[k].as_slice(), t);
        }
        t = ratio(&[pt.st0, pt.zt0], &[dir.st0, dir.zt0], t);
        // The cone's step in the scaled space (W maps the cone onto itself):
        // lambda is well centred where s and z both near the boundary are not,
        // so the quadratic for the step has no cancellation.
        let l = &self.lambda_c;
        t = soc::max_step(l, &(self.w_inv * dir.sc), t);
        soc::max_step(l, &(self.w * dir.zc), t)
    }

    /// Mehrotra's second-order term from the affine direction in `dir`.
    pub fn save_correction(&mut self) {
        let (dir, corr) = (&self.dir, &mut self.corr);
        for k in 0..self.n {
            corr.su[k] = dir.su[k].component_mul(&dir.zu[k]);
            corr.sb[k] = dir.sb[k].component_mul(&dir.zb[k]);
        }
        corr.st0 = dir.st0 * dir.zt0;
        corr.sc = soc::jordan(&(self.w_inv * dir.sc), &(self.w * dir.zc));
    }

    /// `point += a dir`.
    pub fn step(&mut self, a: f64) {
        self.pt.add_assign(&self.dir, a);
    }

    /// Start from the last solve's multipliers and slacks (`pt` as it ended),
    /// for a QP that differs from the last by one SQP step: the primal deltas
    /// start at zero, every inequality's `s` at its natural value `h - G z`, and
    /// each pair is moved inside so that `s z >= mu` (`z` at least `mu`, then
    /// `s` at least `mu / z`). The cone's `s` and `z` both get eigenvalues of at
    /// least `mu`: with `s` only `mu / z0` inside (the terminal multiplier is
    /// about `l1 = 1e4`) its NT scaling broke down often enough that the Case I
    /// run needed 23 % more iterations (26.5 per solve against 21.3).
    /// The deltas must be zero (`x[0] = dx0`), as the solver's warm `reset_point` leaves them.
    pub fn warm_point(&mut self, d: &QpData, mu: f64) {
        let n = self.n;
        self.residuals_at_zero_slacks(d);
        let (pt, res) = (&mut self.pt, &self.res);
        let pair = |s: &mut Vec12, z: &mut Vec12, r: &Vec12| {
            for i in 0..12 {
                z[i] = z[i].max(mu);
                s[i] = (-r[i]).max(mu / z[i]);
            }
        };
        for k in 0..n {
            pair(&mut pt.su[k], &mut pt.zu[k], &res.su[k]);
            pair(&mut pt.sb[k], &mut pt.zb[k], &res.sb[k]);
        }
        pt.zt0 = pt.zt0.max(mu);
        pt.st0 = (-res.st0).max(mu / pt.zt0);
        pt.sc = -res.sc;
        soc::lift(&mut pt.zc, mu);
        soc::lift(&mut pt.sc, mu);
    }

    /// Residuals with every inequality's `s` at zero, so that `-res` of each
    /// group is its natural `s = h - G z` (the start points' first step).
    fn residuals_at_zero_slacks(&mut self, d: &QpData) {
        let pt = &mut self.pt;
        for k in 0..self.n {
            pt.su[k].fill(0.0);
            pt.sb[k].fill(0.0);
        }
        pt.st0 = 0.0;
        pt.sc.fill(0.0);
        self.residuals(d);
    }

    /// Make the start point interior: the slacks at their natural values
    /// (the violation of their constraint, at least 0), `s = h - G z`, and every
    /// `s` and `z` lifted to at least 1 (the cone's: minimum eigenvalue >= 1),
    /// except the slacks' sign rows, whose products are balanced to 1 (below).
    pub fn start_point(&mut self, d: &QpData) {
        let n = self.n;
        let pt = &mut self.pt;
        for k in 1..=n {
            for c in 0..4 {
                let v = pt.x[k][VEL + c];
                pt.sv[k - 1][c] = (v - d.v_ub[k - 1][c]).max(d.v_lb[k - 1][c] - v).max(0.0);
            }
        }
        pt.st = (d.terminal_error(&pt.x[n]).norm() - d.term_radius).max(0.0);
        self.residuals_at_zero_slacks(d);
        let (pt, res) = (&mut self.pt, &self.res);
        let lift = |v: &mut Vec12| v.iter_mut().for_each(|x| *x = x.max(1.0));
        for k in 0..n {
            pt.su[k] = -res.su[k];
            pt.sb[k] = -res.sb[k];
            lift(&mut pt.su[k]);
            lift(&mut pt.sb[k]);
            lift(&mut pt.zu[k]);
            lift(&mut pt.zb[k]);
        }
        pt.sc = -res.sc;
        soc::lift(&mut pt.sc, 1.0);
        soc::lift(&mut pt.zc, 1.0);
        // The slacks' own rows carry the penalty: their multipliers balance the
        // slack's stationarity (`z = l1 + 2 l2 s` minus the others), not 1.
        // With `s` lifted to 1 those pairs would hold `s z ~ l1` (1e6, 1e4) while
        // every other pair holds ~1: `mu` is then set by a handful of rows and
        // Mehrotra's centring `sigma mu` throws every other pair far off the
        // path (measured on Case I QPs: combined steps of 4e-4 after affine steps
        // of 0.44, 21 iterations where 14 do). So their `s` starts at `1 / z`
        // (product 1, as the lifted pairs), or at the slack's value where that is
        // larger (the row is then satisfied exactly).
        for j in 0..n {
            let (zb, sb) = (&mut pt.zb[j], &mut pt.sb[j]);
            for c in 0..4 {
                let r = d.box_l1 + 2.0 * d.box_l2 * pt.sv[j][c] - zb[c] - zb[4 + c];
                zb[8 + c] = r.max(1.0);
                sb[8 + c] = pt.sv[j][c].max(1.0 / zb[8 + c]);
            }
        }
        pt.zt0 = (d.term_l1 + 2.0 * d.term_l2 * pt.st - pt.zc[0]).max(1.0);
        pt.st0 = pt.st.max(1.0 / pt.zt0);
    }
}

#[cfg(test)]
mod tests;
