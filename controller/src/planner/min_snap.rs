//! The minimum-snap QP of one degree of freedom (SPEC §4, paper eqs. 14-16).
//!
//! Decision variables: the control points of the offset `Gamma_e` on `m` equal
//! segments of degree `n` over `[0, Td]`. Objective: `int_0^Td (Gamma_e'''')^2 dt`.
//! Equalities: `Gamma_e` and derivatives 1..3 given at `t = 0`, zero at `t = Td`,
//! C3 at the joints. Inequalities: the convex hull of the derivative control points
//! of the reference `Gamma_d = Gamma_m - Gamma_e` (the dock moves at a constant
//! rate, so `Gamma_d' = Gamma_m' - Gamma_e'`, `Gamma_d'' = -Gamma_e''`) inside the
//! rate and acceleration bounds, and optionally the control points of `Gamma_d`
//! inside a per-segment corridor.
//!
//! Rows are written in the normalised parameter `s` (coefficients are small
//! integers) so the problem is well scaled whatever `Td`; the solution is then
//! projected onto the equality constraints so the boundary conditions hold to
//! round-off.

use super::bezier::{self, difference_coefficient, falling_factorial};
use crate::error::Error;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use nalgebra::{DMatrix, DVector};

/// Number of boundary conditions at each end (value and derivatives 1..3).
const BOUNDARY_ORDER: usize = 4;
/// Interior-point tolerances (gap and feasibility).
const SOLVER_TOL: f64 = 1e-10;
/// Largest violation of a (normalised) inequality row accepted after polishing.
const INEQUALITY_SLACK: f64 = 1e-8;

/// Segment layout shared by the four DOFs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    pub segments: usize,
    pub degree: usize,
    pub td: f64,
}

impl Layout {
    pub fn seg_duration(&self) -> f64 {
        self.td / self.segments as f64
    }
    fn points(&self) -> usize {
        self.degree + 1
    }
    fn vars(&self) -> usize {
        self.segments * self.points()
    }
    fn idx(&self, seg: usize, i: usize) -> usize {
        seg * self.points() + i
    }
}

/// What one DOF must satisfy.
#[derive(Debug, Clone)]
pub(crate) struct DofRequest<'a> {
    /// DOF name for messages (`x`, `y`, `z`, `psi`).
    pub name: &'static str,
    /// Unit of the DOF (`m` or `rad`).
    pub unit: &'static str,
    /// `Gamma_e` and its time derivatives 1..3 at `t = 0`.
    pub start: [f64; BOUNDARY_ORDER],
    /// `Gamma_m(0)` of this DOF (for corridors).
    pub dock_value0: f64,
    /// `Gamma_m'` of this DOF (constant).
    pub dock_rate: f64,
    /// Bound on `|Gamma_d'|` and the name of its setting.
    pub rate_max: (f64, &'static str),
    /// Bound on `|Gamma_d''|` and the name of its setting.
    pub acc_max: (f64, &'static str),
    /// Optional `(lower, upper)` bounds on the control points of `Gamma_d`, one per segment.
    pub corridor: Option<&'a [(f64, f64)]>,
}

/// Sparse row `sum coeff * x[idx] (<=|=) rhs`.
struct Row {
    terms: Vec<(usize, f64)>,
    rhs: f64,
}

/// Control points of `Gamma_e` (segment-major, `degree + 1` per segment) and the
/// snap cost `int (Gamma_e'''')^2 dt`.
pub(crate) struct DofSolution {
    pub ctrl: Vec<f64>,
    pub snap_cost: f64,
}

/// Solve the QP of one DOF.
pub(crate) fn solve(layout: &Layout, req: &DofRequest<'_>) -> Result<DofSolution, Error> {
    precheck(layout, req)?;
    let eq = equality_rows(layout, req);
    let ineq = inequality_rows(layout, req);
    let nv = layout.vars();

    // Objective: block-diagonal snap Hessian in s (T = 1), normalised; the argmin
    // does not depend on a positive scale.
    let h1 = bezier::snap_hessian(layout.degree, 1.0);
    let hmax = h1.amax();
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    for seg in 0..layout.segments {
        for i in 0..layout.points() {
            for j in i..layout.points() {
                let v = h1[(i, j)] / hmax;
                if v != 0.0 {
                    pi.push(layout.idx(seg, i));
                    pj.push(layout.idx(seg, j));
                    pv.push(v);
                }
            }
        }
    }
    let p = CscMatrix::new_from_triplets(nv, nv, pi, pj, pv);
    let q = vec![0.0; nv];

    let rows: Vec<&Row> = eq.iter().chain(ineq.iter()).collect();
    let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
    for (r, row) in rows.iter().enumerate() {
        for &(c, v) in &row.terms {
            ai.push(r);
            aj.push(c);
            av.push(v);
        }
    }
    let a = CscMatrix::new_from_triplets(rows.len(), nv, ai, aj, av);
    let b: Vec<f64> = rows.iter().map(|r| r.rhs).collect();
    let cones = [ZeroConeT(eq.len()), NonnegativeConeT(ineq.len())];

    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(SOLVER_TOL)
        .tol_gap_rel(SOLVER_TOL)
        .tol_feas(SOLVER_TOL)
        .tol_ktratio(1e-8)
        .build()
        .map_err(|e| Error::Solver(format!("planner QP settings: {e}")))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|e| Error::Solver(format!("planner QP setup ({}): {e}", req.name)))?;
    solver.solve();

    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            return Err(infeasible(layout, req));
        }
        status => {
            return Err(Error::Solver(format!(
                "planner QP for {} ended with status {status:?}; td = {} s may be too short for the bounds",
                req.name, layout.td
            )));
        }
    }
    let mut x = DVector::from_column_slice(&solver.solution.x);
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::Solver(format!(
            "planner QP for {} returned non-finite control points",
            req.name
        )));
    }
    project_onto(&eq, nv, &mut x)?;

    let worst = ineq
        .iter()
        .map(|r| r.terms.iter().map(|&(c, v)| v * x[c]).sum::<f64>() - r.rhs)
        .fold(0.0_f64, f64::max);
    if worst > INEQUALITY_SLACK {
        return Err(Error::Solver(format!(
            "planner QP for {}: polished solution violates a bound by {worst:.3e} (normalised); \
             td = {} s is probably at the edge of feasibility",
            req.name, layout.td
        )));
    }

    let h = bezier::snap_hessian(layout.degree, layout.seg_duration());
    let snap_cost = (0..layout.segments)
        .map(|seg| {
            let c = x.rows(layout.idx(seg, 0), layout.points());
            (c.transpose() * &h * c)[(0, 0)]
        })
        .sum();
    Ok(DofSolution {
        ctrl: x.as_slice().to_vec(),
        snap_cost,
    })
}

/// Necessary conditions checked before the QP, for a precise message.
fn precheck(layout: &Layout, req: &DofRequest<'_>) -> Result<(), Error> {
    let (rate_max, rate_name) = req.rate_max;
    let start_rate = req.dock_rate - req.start[1];
    if start_rate.abs() > rate_max {
        return Err(Error::Infeasible(format!(
            "the UUV's initial {} rate {start_rate:.4} {}/s exceeds {rate_name} = {rate_max} {}/s",
            req.name, req.unit, req.unit
        )));
    }
    // Gamma_d(Td) - Gamma_d(0) = Gamma_m'(Td) + Gamma_e(0).
    let travel = (req.dock_rate * layout.td + req.start[0]).abs();
    if travel > rate_max * layout.td {
        return Err(Error::Infeasible(format!(
            "td = {} s is too short: the {} reference must move {travel:.4} {} with |rate| <= \
             {rate_name} = {rate_max} {}/s, which needs td >= {:.4} s",
            layout.td,
            req.name,
            req.unit,
            req.unit,
            travel / rate_max
        )));
    }
    Ok(())
}

fn infeasible(layout: &Layout, req: &DofRequest<'_>) -> Error {
    let corridor = if req.corridor.is_some() {
        " and the safe corridors"
    } else {
        ""
    };
    Error::Infeasible(format!(
        "no {}-segment degree-{} reference for {} over td = {} s satisfies |rate| <= {} = {} {u}/s, \
         |acceleration| <= {} = {} {u}/s^2{corridor} (checked on the Bezier convex hull, which is \
         conservative); increase td or relax the bounds",
        layout.segments,
        layout.degree,
        req.name,
        layout.td,
        req.rate_max.1,
        req.rate_max.0,
        req.acc_max.1,
        req.acc_max.0,
        u = req.unit,
    ))
}

/// `sum_l difference_coefficient(k, l) c[first + l]` as sparse terms, scaled.
fn difference_terms(
    layout: &Layout,
    seg: usize,
    first: usize,
    k: usize,
    scale: f64,
) -> Vec<(usize, f64)> {
    (0..=k)
        .map(|l| {
            (
                layout.idx(seg, first + l),
                scale * difference_coefficient(k, l),
            )
        })
        .collect()
}

fn equality_rows(layout: &Layout, req: &DofRequest<'_>) -> Vec<Row> {
    let n = layout.degree;
    let t = layout.seg_duration();
    let last = layout.segments - 1;
    let mut rows = Vec::new();
    for k in 0..BOUNDARY_ORDER {
        // d^k/dt^k at s = 0 is T^-k n!/(n-k)! Delta^k c_0.
        rows.push(Row {
            terms: difference_terms(layout, 0, 0, k, 1.0),
            rhs: req.start[k] * t.powi(k as i32) / falling_factorial(n, k),
        });
        rows.push(Row {
            terms: difference_terms(layout, last, n - k, k, 1.0),
            rhs: 0.0,
        });
        for seg in 0..last {
            // Equal durations: equal t-derivatives <=> equal s-derivatives.
            let mut terms = difference_terms(layout, seg, n - k, k, 1.0);
            terms.extend(difference_terms(layout, seg + 1, 0, k, -1.0));
            rows.push(Row { terms, rhs: 0.0 });
        }
    }
    rows
}

fn inequality_rows(layout: &Layout, req: &DofRequest<'_>) -> Vec<Row> {
    let n = layout.degree;
    let nf = n as f64;
    let t = layout.seg_duration();
    let (rate_max, _) = req.rate_max;
    let (acc_max, _) = req.acc_max;
    let mut rows = Vec::new();
    for seg in 0..layout.segments {
        // Gamma_d' control points: dock_rate - (n/T) Delta c_i, i = 0..n-1.
        for i in 0..n {
            rows.push(Row {
                terms: difference_terms(layout, seg, i, 1, 1.0),
                rhs: (rate_max + req.dock_rate) * t / nf,
            });
            rows.push(Row {
                terms: difference_terms(layout, seg, i, 1, -1.0),
                rhs: (rate_max - req.dock_rate) * t / nf,
            });
        }
        // Gamma_d'' control points: -(n(n-1)/T^2) Delta^2 c_i, i = 0..n-2.
        let acc_rhs = acc_max * t * t / (nf * (nf - 1.0));
        for i in 0..(n - 1) {
            for sign in [1.0, -1.0] {
                rows.push(Row {
                    terms: difference_terms(layout, seg, i, 2, sign),
                    rhs: acc_rhs,
                });
            }
        }
        // Gamma_d control points: Gamma_m is linear, its degree-n points are
        // Gamma_m(t_j) + Gamma_m' T i/n; Gamma_d points are those minus c_i.
        if let Some(&(lo, hi)) = req.corridor.and_then(|c| c.get(seg)) {
            let t0 = seg as f64 * t;
            for i in 0..=n {
                let base = req.dock_value0 + req.dock_rate * (t0 + t * i as f64 / nf);
                let c = layout.idx(seg, i);
                if hi.is_finite() {
                    rows.push(Row {
                        terms: vec![(c, -1.0)],
                        rhs: hi - base,
                    });
                }
                if lo.is_finite() {
                    rows.push(Row {
                        terms: vec![(c, 1.0)],
                        rhs: base - lo,
                    });
                }
            }
        }
    }
    rows
}

/// Least-change projection of `x` onto `{x : A x = b}` (rows `eq`).
fn project_onto(eq: &[Row], nv: usize, x: &mut DVector<f64>) -> Result<(), Error> {
    let mut a = DMatrix::<f64>::zeros(eq.len(), nv);
    let mut r = DVector::zeros(eq.len());
    for (i, row) in eq.iter().enumerate() {
        let mut ax = 0.0;
        for &(c, v) in &row.terms {
            a[(i, c)] += v;
            ax += v * x[c];
        }
        r[i] = ax - row.rhs;
    }
    let gram = &a * a.transpose();
    let chol = gram.cholesky().ok_or_else(|| {
        Error::Solver("planner equality constraints are rank deficient".to_string())
    })?;
    *x -= a.transpose() * chol.solve(&r);
    Ok(())
}
