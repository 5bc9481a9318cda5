//! The exact solution of a QP of [`QpData`], to measure both solvers against:
//! independent of either (dense linear algebra on the QP condensed onto the
//! thrust) and checked against the QP's optimality conditions, not trusted.
//!
//! Condensed (`x_k = f_k + G_k u`) and with the slacks eliminated, the QP is
//!
//! ```text
//! min  0.5 u' H u + q' u + sum_r phi(v_r(u)) + psi(|e(u)| - radius)
//! s.t. lb <= u <= ub
//! ```
//!
//! with `v_r` the excess of velocity-box row `r` over its bound (affine in
//! `u`), `e = diag(term_scale) (term_center - x_N)` (affine in `u`), and each
//! penalty `l1 max(0, t) + l2 max(0, t)^2` (the slack's price). It is strictly
//! convex (R > 0), so its solution is unique. On a face (which thrusts are held
//! at which bound, and for each penalty whether its argument is below, at or
//! beyond the kink at zero) the optimum solves a smooth equality-constrained
//! problem, by Newton on its KKT system: one step where only linear rows are
//! on their kinks, quadratic convergence with the cone on its boundary or
//! beyond. The face is then corrected from the multipliers and the residuals
//! (a primal-dual active-set method) until the optimality conditions hold to
//! rounding.

// Index loops over the condensed vectors read closer to the maths.
#![allow(clippy::needless_range_loop)]

use controller::model::State;
use controller::nmpc::qp::{QpData, QpSolution, VEL};
use controller::Thrust;
use nalgebra::{DMatrix, DVector};

/// The QP condensed onto the thrust (newtons): `x_k = f_k + G_k u`, cost
/// `0.5 u' H u + q' u` (up to a constant, without the slacks' terms), box
/// `lb <= u <= ub`.
pub struct Condensed {
    pub f: Vec<State>,
    pub g: Vec<DMatrix<f64>>,
    pub h: DMatrix<f64>,
    pub q: DVector<f64>,
    pub lb: DVector<f64>,
    pub ub: DVector<f64>,
}

pub fn condense(d: &QpData) -> Condensed {
    let n = d.n;
    let nu = 6 * n;
    let mut f = vec![d.dx0];
    let mut g = vec![DMatrix::<f64>::zeros(8, nu)];
    for k in 0..n {
        let ak = DMatrix::from_column_slice(8, 8, d.a[k].as_slice());
        let mut gk = &ak * &g[k];
        gk.view_mut((0, 6 * k), (8, 6))
            .copy_from(&DMatrix::from_column_slice(8, 6, d.b[k].as_slice()));
        f.push(d.a[k] * f[k] + d.c[k]);
        g.push(gk);
    }
    let mut h = DMatrix::<f64>::zeros(nu, nu);
    let mut q = DVector::<f64>::zeros(nu);
    for k in 0..=n {
        let qg = DMatrix::from_fn(8, nu, |i, j| d.q_diag[k][i] * g[k][(i, j)]);
        h += g[k].transpose() * qg;
        let lin = d.q_diag[k].component_mul(&f[k]) + d.q_lin[k];
        q += g[k].transpose() * DVector::from_column_slice(lin.as_slice());
    }
    let (mut lb, mut ub) = (DVector::zeros(nu), DVector::zeros(nu));
    for k in 0..n {
        for i in 0..6 {
            // The rate term `0.5 sum_{k>=0} (du_k - du_{k-1})' S (..)`, du_{-1} = 0.
            h[(6 * k + i, 6 * k + i)] += d.r_diag[k][i] + d.rate[i];
            if k > 0 {
                let (a, b) = (6 * k + i, 6 * (k - 1) + i);
                h[(b, b)] += d.rate[i];
                h[(a, b)] -= d.rate[i];
                h[(b, a)] -= d.rate[i];
            }
            q[6 * k + i] += d.r_lin[k][i];
            lb[6 * k + i] = d.u_lb[k][i];
            ub[6 * k + i] = d.u_ub[k][i];
        }
    }
    Condensed { f, g, h, q, lb, ub }
}

/// Where a penalty's argument lies on a face: below the kink (no term), on it
/// (an equality, its multiplier in `[0, l1]`), or beyond it (a smooth term).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Side {
    Below,
    At,
    Beyond,
}

impl Side {
    /// Of a value `t` of the argument, with `tol` counting as the kink.
    fn of(t: f64, tol: f64) -> Self {
        if t > tol {
            Side::Beyond
        } else if t >= -tol {
            Side::At
        } else {
            Side::Below
        }
    }
}

/// A face: per thrust 0 free, 1 held at the upper bound, -1 at the lower one;
/// per velocity row and for the cone, their [`Side`].
#[derive(Debug, Clone, PartialEq)]
struct Face {
    held: Vec<i8>,
    rows: Vec<Side>,
    cone: Side,
}

/// The penalised terms, affine in the thrust: velocity-row excesses
/// `v = rows u + row0` (for stage k = 1..N, rows 8(k-1) .. 8(k-1)+3 are the
/// upper ones `x - v_ub`, the next four the lower ones `v_lb - x`; a
/// component's pair shares the slack `sv[k-1]`, and at most one of them is
/// positive) and the terminal error `e = cone u + cone0`.
struct Penalties {
    rows: DMatrix<f64>,
    row0: DVector<f64>,
    cone: DMatrix<f64>,
    cone0: DVector<f64>,
}

impl Penalties {
    fn new(d: &QpData, c: &Condensed) -> Self {
        let n = d.n;
        let nu = 6 * n;
        let mut rows = DMatrix::zeros(8 * n, nu);
        let mut row0 = DVector::zeros(8 * n);
        for k in 0..n {
            for comp in 0..4 {
                let i = VEL + comp;
                let (up, lo) = (8 * k + comp, 8 * k + 4 + comp);
                for j in 0..nu {
                    rows[(up, j)] = c.g[k + 1][(i, j)];
                    rows[(lo, j)] = -c.g[k + 1][(i, j)];
                }
                row0[up] = c.f[k + 1][i] - d.v_ub[k][comp];
                row0[lo] = d.v_lb[k][comp] - c.f[k + 1][i];
            }
        }
        let w = DVector::from_column_slice(d.term_scale.as_slice());
        let cone = -DMatrix::from_fn(8, nu, |i, j| w[i] * c.g[n][(i, j)]);
        let cone0 = DVector::from_fn(8, |i, _| w[i] * (d.term_center[i] - c.f[n][i]));
        Self {
            rows,
            row0,
            cone,
            cone0,
        }
    }
}

/// How one face's optimum came out: the thrust, the multipliers of the rows
/// on their kinks (in row order) and of the cone's `|e| - radius` (0 unless
/// at it), and the stationarity residual `grad L` (zero on the free thrusts).
struct FaceOptimum {
    u: DVector<f64>,
    row_mult: DVector<f64>,
    cone_mult: f64,
    grad: DVector<f64>,
}

/// The exact solution of `d`, found from the face of `guess` (a solution from
/// either solver under test: only the start comes from it), or `None` if the
/// optimality conditions do not hold to rounding within 50 faces, or a face's
/// KKT system is singular (linearly dependent constraints on it).
pub fn exact_qp(d: &QpData, guess: &QpSolution) -> Option<QpSolution> {
    let c = condense(d);
    let p = Penalties::new(d, &c);
    let n = d.n;
    let nu = 6 * n;
    let u_scale = d.u_scale;
    let radius = d.term_radius;
    let guess_u = DVector::from_fn(nu, |i, _| guess.du[i / 6][i % 6]);
    // The guess's face, read with a guess's accuracy; what it misreads the
    // corrections below put right.
    let read = 1e-6;
    let mut face = Face {
        held: (0..nu)
            .map(|i| {
                if guess_u[i] >= c.ub[i] - read * u_scale {
                    1
                } else if guess_u[i] <= c.lb[i] + read * u_scale {
                    -1
                } else {
                    0
                }
            })
            .collect(),
        rows: (&p.rows * &guess_u + &p.row0)
            .iter()
            .map(|v| Side::of(*v, read))
            .collect(),
        cone: Side::of(
            (&p.cone * &guess_u + &p.cone0).norm() - radius,
            read * radius.max(1.0),
        ),
    };
    let mut seen: Vec<Face> = Vec::new();
    let mut start = guess_u;
    for _ in 0..50 {
        let opt = face_optimum(d, &c, &p, &face, &start)?;
        let next = corrected(d, &c, &p, &face, &opt)?;
        if next == face {
            return Some(solution(d, &c, &p, &opt.u));
        }
        if seen.contains(&next) {
            return None;
        }
        seen.push(face);
        face = next;
        start = opt.u;
    }
    None
}

/// The smooth part of the objective on a face at a point: its gradient and
/// Hessian (the quadratic, the penalties beyond their kinks, and the cone's
/// curvature times its multiplier where it is on its boundary), the gradient
/// of the cone's `|e| - radius` (zero where it is below its kink), and `|e|`.
struct Derivatives {
    grad: DVector<f64>,
    hess: DMatrix<f64>,
    cone_grad: DVector<f64>,
    rho: f64,
}

/// [`Derivatives`] on `face` at `u`, the cone's multiplier `cone_mult`;
/// `None` where `|e|` is zero with the cone not below its kink (no gradient).
fn derivatives(
    d: &QpData,
    c: &Condensed,
    p: &Penalties,
    face: &Face,
    u: &DVector<f64>,
    cone_mult: f64,
) -> Option<Derivatives> {
    let nu = u.len();
    let (mut grad, mut hess) = (&c.h * u + &c.q, c.h.clone());
    let v = &p.rows * u + &p.row0;
    for r in (0..face.rows.len()).filter(|&r| face.rows[r] == Side::Beyond) {
        let a = p.rows.row(r).transpose();
        grad.axpy(d.box_l1 + 2.0 * d.box_l2 * v[r], &a, 1.0);
        hess.ger(2.0 * d.box_l2, &a, &a, 1.0);
    }
    // |e| - radius: gradient J' e^ and Hessian J' (I - e^ e^') J / |e|.
    let e = &p.cone * u + &p.cone0;
    let rho = e.norm();
    let mut cone_grad = DVector::zeros(nu);
    if face.cone != Side::Below {
        if rho < 1e-12 {
            return None;
        }
        let unit = &e / rho;
        cone_grad = p.cone.transpose() * &unit;
        let proj = DMatrix::identity(8, 8) - &unit * unit.transpose();
        let curv = p.cone.transpose() * proj * &p.cone / rho;
        if face.cone == Side::Beyond {
            let slope = d.term_l1 + 2.0 * d.term_l2 * (rho - d.term_radius);
            grad.axpy(slope, &cone_grad, 1.0);
            hess += curv * slope + &cone_grad * cone_grad.transpose() * (2.0 * d.term_l2);
        } else {
            hess += curv * cone_mult;
        }
    }
    Some(Derivatives {
        grad,
        hess,
        cone_grad,
        rho,
    })
}

/// The optimum of the smooth problem on `face`, by Newton on its KKT system
/// from `start` (its held thrusts moved onto their bounds).
fn face_optimum(
    d: &QpData,
    c: &Condensed,
    p: &Penalties,
    face: &Face,
    start: &DVector<f64>,
) -> Option<FaceOptimum> {
    let nu = c.q.len();
    let free: Vec<usize> = (0..nu).filter(|&i| face.held[i] == 0).collect();
    let at: Vec<usize> = (0..face.rows.len())
        .filter(|&r| face.rows[r] == Side::At)
        .collect();
    let cone_at = face.cone == Side::At;
    let (nf, m) = (free.len(), at.len() + usize::from(cone_at));
    let mut u = DVector::from_fn(nu, |i, _| match face.held[i] {
        1 => c.ub[i],
        -1 => c.lb[i],
        _ => start[i],
    });
    let mut row_mult = DVector::zeros(at.len());
    let mut cone_mult = 0.0;
    let mut last_size = f64::INFINITY;
    for iter in 0..50 {
        let dv = derivatives(d, c, p, face, &u, cone_mult)?;
        // [hess C'; C 0] [du; mult] = [-grad; -residual] on the free thrusts,
        // C the gradients of the rows (and the cone) on their kinks.
        let mut kkt = DMatrix::zeros(nf + m, nf + m);
        let mut rhs = DVector::zeros(nf + m);
        for (a, &i) in free.iter().enumerate() {
            for (b, &j) in free.iter().enumerate() {
                kkt[(a, b)] = dv.hess[(i, j)];
            }
            rhs[a] = -dv.grad[i];
        }
        let mut constrain = |s: usize, gradient: &dyn Fn(usize) -> f64, residual: f64| {
            for (a, &i) in free.iter().enumerate() {
                kkt[(nf + s, a)] = gradient(i);
                kkt[(a, nf + s)] = gradient(i);
            }
            rhs[nf + s] = -residual;
        };
        for (s, &r) in at.iter().enumerate() {
            let v = p.rows.row(r).dot(&u.transpose()) + p.row0[r];
            constrain(s, &|i| p.rows[(r, i)], v);
        }
        if cone_at {
            constrain(m - 1, &|i| dv.cone_grad[i], dv.rho - d.term_radius);
        }
        // (Every thrust held and no kink on the face: nothing to solve.)
        let step = if nf + m == 0 {
            rhs
        } else {
            kkt.lu().solve(&rhs)?
        };
        if !step.iter().all(|v| v.is_finite()) {
            return None;
        }
        for (a, &i) in free.iter().enumerate() {
            u[i] += step[a];
        }
        row_mult.copy_from(&step.rows(nf, at.len()));
        if cone_at {
            cone_mult = step[nf + m - 1];
        }
        // Converged once a step moves the thrust by 1e-10 of its bound, or no
        // longer shrinks it once below 1e-8 of it (the first step of a face
        // with linear rows alone is exact to the conditioning, the next ones
        // are rounding, up to 3e-9 of the bound in the allocation's weakly
        // curved null space; the cone's Newton converges quadratically). What
        // decides is the stationarity check of the result, in `corrected`.
        let size = step.rows(0, nf).amax();
        let stalled = size >= 0.5 * last_size && size <= 1e-8 * d.u_scale;
        last_size = size;
        if iter > 0 && (size <= 1e-10 * d.u_scale || stalled) {
            let dv = derivatives(d, c, p, face, &u, cone_mult)?;
            let mut grad = dv.grad;
            for (s, &r) in at.iter().enumerate() {
                grad.axpy(row_mult[s], &p.rows.row(r).transpose(), 1.0);
            }
            grad.axpy(cone_mult, &dv.cone_grad, 1.0);
            return Some(FaceOptimum {
                u,
                row_mult,
                cone_mult,
                grad,
            });
        }
    }
    None
}

/// The face the optimality conditions at `opt` call for: `face` itself where
/// they hold to rounding (`None` if the free thrusts are not stationary or a
/// penalty's argument is off the kink it is held at);
/// otherwise every violated condition moved (free thrusts past a bound held
/// there, held ones whose multiplier has the wrong sign freed, penalties whose
/// argument or multiplier lies outside their side's range moved to the side it
/// points to).
fn corrected(
    d: &QpData,
    c: &Condensed,
    p: &Penalties,
    face: &Face,
    opt: &FaceOptimum,
) -> Option<Face> {
    let u = &opt.u;
    let tol_u = 1e-10 * d.u_scale;
    // Gradients are compared with the size of the terms that make them on
    // this face.
    let mut g_scale = 1.0 + (&c.h * u).amax() + c.q.amax();
    if face.rows.iter().any(|r| *r != Side::Below) {
        g_scale += d.box_l1 * p.rows.amax();
    }
    if face.cone != Side::Below {
        g_scale += d.term_l1 * p.cone.amax();
    }
    let tol_g = 1e-10 * g_scale;
    let mut next = face.clone();
    for i in 0..u.len() {
        next.held[i] = match face.held[i] {
            1 if opt.grad[i] > tol_g => 0,
            -1 if opt.grad[i] < -tol_g => 0,
            0 if u[i] > c.ub[i] + tol_u => 1,
            0 if u[i] < c.lb[i] - tol_u => -1,
            // A free thrust the Newton left off stationarity: no answer.
            0 if opt.grad[i].abs() > tol_g => return None,
            h => h,
        };
    }
    let v = &p.rows * u + &p.row0;
    let tol_v = 1e-10;
    let mut s = 0;
    for r in 0..face.rows.len() {
        next.rows[r] = match face.rows[r] {
            Side::Below if v[r] > tol_v => Side::At,
            Side::Beyond if v[r] < -tol_v => Side::At,
            // A row the Newton left off its kink: no answer.
            Side::At if v[r].abs() > tol_v => return None,
            Side::At => {
                let mult = opt.row_mult[s];
                s += 1;
                side_of_multiplier(mult, d.box_l1)
            }
            side => side,
        };
    }
    let t = (&p.cone * u + &p.cone0).norm() - d.term_radius;
    let tol_t = 1e-10 * d.term_radius.max(1.0);
    next.cone = match face.cone {
        Side::Below if t > tol_t => Side::At,
        Side::Beyond if t < -tol_t => Side::At,
        Side::At if t.abs() > tol_t => return None,
        Side::At => side_of_multiplier(opt.cone_mult, d.term_l1),
        side => side,
    };
    Some(next)
}

/// The side a penalty on its kink moves to for its multiplier: it stays where
/// the multiplier lies in the subgradient `[0, l1]` (to 1e-8 of `l1`).
fn side_of_multiplier(mult: f64, l1: f64) -> Side {
    let tol = 1e-8 * l1;
    if mult < -tol {
        Side::Below
    } else if mult > l1 + tol {
        Side::Beyond
    } else {
        Side::At
    }
}

/// The QP's solution at thrust `u`: the states, the slacks each penalty's
/// argument calls for, and the thrust.
fn solution(d: &QpData, c: &Condensed, p: &Penalties, u: &DVector<f64>) -> QpSolution {
    let n = d.n;
    let mut s = QpSolution::new(n);
    for k in 0..n {
        s.du[k] = Thrust::from_column_slice(&u.as_slice()[6 * k..6 * k + 6]);
    }
    for k in 0..=n {
        let x = DVector::from_column_slice(c.f[k].as_slice()) + &c.g[k] * u;
        s.dx[k] = State::from_column_slice(x.as_slice());
    }
    let v = &p.rows * u + &p.row0;
    for k in 0..n {
        for comp in 0..4 {
            s.sv[k][comp] = v[8 * k + comp].max(v[8 * k + 4 + comp]).max(0.0);
        }
    }
    s.st = ((&p.cone * u + &p.cone0).norm() - d.term_radius).max(0.0);
    s
}
