//! The equalities of the active-set Newton beside the thrust bounds: velocity
//! rows held on their bound with a zero slack, and the terminal cone on its
//! boundary. Each is a row `a' dx_k + gap = 0` on one stage's state.
//!
//! A Riccati pass is linear in the gradients it is given, so the step is
//! affine in the rows' multipliers `nu`: the pass with `nu = 0` gives the base
//! step, one pass per row with that row's `a` as the only gradient gives the
//! step per unit multiplier, and the rows' values after the step are
//! `r + S nu` with `S_ij = a_i' dx_{k_i}(a_j)`. `-S = A K^-1 A'` (`K` the
//! reduced Hessian on the free thrusts) is symmetric positive semidefinite,
//! so `nu` comes from a Cholesky factorisation of `-S` (a Schur complement, as
//! in an equality-constrained LQR), and a last pass with `nu`'s gradients
//! gives the combined step: `m + 2` passes on one factorisation for `m` rows
//! (one row: the unit step scaled, `2` passes). A row that depends on the
//! others on the free thrusts (commonly one whose state no free thrust moves:
//! the held ones fix it) has a zero pivot; it is left out with multiplier
//! zero, and the set's correction then moves it by its value.

use super::cache::RiccatiCache;
use crate::model::State;
use crate::nmpc::qp::QpData;
use crate::thrusters::Thrust;

/// Rows held at once; a set with more is not tried (the interior point
/// answers). Measured on the 10,000 random QPs of the tests: at most 54
/// velocity rows on their bound at a solution, 8 at the median of those that
/// have any; in the closed loop the box is rarely reached.
pub const MAX_EQUALITIES: usize = 64;

/// What a row holds, to hand its multiplier back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Held {
    /// The terminal cone on its boundary, `|e| - r = 0`.
    Cone,
    /// Velocity component `comp` of stage `stage` (1..=N) on its bound.
    Velocity { stage: usize, comp: usize },
}

impl Held {
    /// The state `x_k` (k = 1..=N) the row reads: the terminal one for the cone.
    fn stage(&self, n: usize) -> usize {
        match *self {
            Held::Cone => n,
            Held::Velocity { stage, .. } => stage,
        }
    }
}

/// One row `a' dx_k + gap = 0` of a Newton step, `k` its `held.stage(N)`.
#[derive(Debug, Clone, Copy)]
pub struct Equality {
    pub held: Held,
    /// The row's gradient in that state.
    pub a: State,
    /// Its value at the current point.
    pub gap: f64,
}

/// The rows of one Newton step, their multipliers, and the scratch of the
/// Schur complement, sized once.
#[derive(Debug, Clone)]
pub struct Equalities {
    pub rows: Vec<Equality>,
    /// After [`RiccatiCache::equality_step`]: the rows' multipliers, in
    /// row order.
    pub mult: Vec<f64>,
    /// `-S`, row-major with stride `rows.len()`, then its Cholesky factor.
    schur: Vec<f64>,
    /// The base step (multipliers zero): thrust, states, dynamics multipliers.
    step_u: Vec<Thrust>,
    step_x: Vec<State>,
    step_y: Vec<State>,
}

impl Equalities {
    pub fn new(n: usize) -> Self {
        Self {
            rows: Vec::with_capacity(MAX_EQUALITIES),
            mult: vec![0.0; MAX_EQUALITIES],
            schur: vec![0.0; MAX_EQUALITIES * MAX_EQUALITIES],
            step_u: vec![Thrust::zeros(); n],
            step_x: vec![State::zeros(); n + 1],
            step_y: vec![State::zeros(); n],
        }
    }

    /// Add a row; false (nothing added) where [`MAX_EQUALITIES`] are held.
    pub fn push(&mut self, row: Equality) -> bool {
        if self.rows.len() == MAX_EQUALITIES {
            return false;
        }
        self.rows.push(row);
        true
    }
}

impl RiccatiCache {
    /// After the pass of one Newton step (its direction in `dir`, every row's
    /// multiplier taken as zero; the factors in place): the step that meets
    /// the independent rows' linearisations, into `dir`, with the
    /// multipliers in `eq.mult` (zero for a dependent row). False where `-S`
    /// is not positive semidefinite or a number is not finite; `dir` is then
    /// unspecified.
    pub fn equality_step(&mut self, d: &QpData, eq: &mut Equalities) -> bool {
        let n = self.n;
        let m = eq.rows.len();
        eq.step_u.copy_from_slice(&self.dir.u);
        eq.step_x.copy_from_slice(&self.dir.x);
        eq.step_y.copy_from_slice(&self.dir.y);
        for (i, row) in eq.rows.iter().enumerate() {
            eq.mult[i] = row.gap + row.a.dot(&eq.step_x[row.held.stage(n)]);
        }
        for j in 0..m {
            self.clear_pass_terms();
            self.add_row_gradient(&eq.rows[j], 1.0);
            self.riccati_pass(d);
            // The lower triangle, the one the factorisation reads.
            for (i, row) in eq.rows.iter().enumerate().skip(j) {
                eq.schur[i * m + j] = -row.a.dot(&self.dir.x[row.held.stage(n)]);
            }
        }
        if m == 1 && eq.schur[0] != 0.0 {
            // The unit step scaled: no third pass (and, for the cone alone,
            // the step the Newton took before the velocity rows were held).
            let nu = eq.mult[0] / eq.schur[0];
            eq.mult[0] = nu;
            for k in 0..n {
                self.dir.u[k] = eq.step_u[k] + self.dir.u[k] * nu;
                self.dir.x[k + 1] = eq.step_x[k + 1] + self.dir.x[k + 1] * nu;
                self.dir.y[k] = eq.step_y[k] + self.dir.y[k] * nu;
            }
            return nu.is_finite();
        }
        if !cholesky_solve(&mut eq.schur[..m * m], m, &mut eq.mult[..m]) {
            return false;
        }
        self.clear_pass_terms();
        for (row, nu) in eq.rows.iter().zip(&eq.mult) {
            self.add_row_gradient(row, *nu);
        }
        self.riccati_pass(d);
        for k in 0..n {
            self.dir.u[k] += eq.step_u[k];
            self.dir.x[k + 1] += eq.step_x[k + 1];
            self.dir.y[k] += eq.step_y[k];
        }
        true
    }

    /// Every gradient and residual a Riccati pass reads set to zero.
    fn clear_pass_terms(&mut self) {
        let n = self.n;
        self.g_u.iter_mut().for_each(|v| v.fill(0.0));
        self.g_x.iter_mut().for_each(|v| v.fill(0.0));
        self.res.y.iter_mut().for_each(|v| v.fill(0.0));
        self.p_vec[n].fill(0.0);
    }

    /// `w a` added to the gradient of the row's state (the terminal one is
    /// the pass's `p_vec[N]`).
    fn add_row_gradient(&mut self, row: &Equality, w: f64) {
        let k = row.held.stage(self.n);
        let g = if k == self.n {
            &mut self.p_vec[k]
        } else {
            &mut self.g_x[k]
        };
        *g += row.a * w;
    }
}

/// Solve `M z = b` in place (`b` becomes `z`) for the symmetric positive
/// semidefinite `M` in the first `m * m` entries of `a` (row-major; the lower
/// triangle is read and overwritten by its Cholesky factor). A pivot within
/// rounding of zero (`1e-12` of its diagonal: a row dependent on the ones
/// before it) leaves its row out, `z_j = 0`; false where a pivot is negative
/// beyond that (not semidefinite) or a number is not finite.
fn cholesky_solve(a: &mut [f64], m: usize, b: &mut [f64]) -> bool {
    const ROUNDING: f64 = 1e-12;
    for j in 0..m {
        let diag = a[j * m + j];
        let mut pivot = diag;
        for k in 0..j {
            pivot -= a[j * m + k] * a[j * m + k];
        }
        if pivot < -ROUNDING * diag.abs() || !pivot.is_finite() {
            return false;
        }
        // Left out: a zero column of the factor, read as such below.
        let l = if pivot > ROUNDING * diag {
            pivot.sqrt()
        } else {
            0.0
        };
        a[j * m + j] = l;
        for i in j + 1..m {
            let mut s = a[i * m + j];
            for k in 0..j {
                s -= a[i * m + k] * a[j * m + k];
            }
            a[i * m + j] = if l > 0.0 { s / l } else { 0.0 };
        }
    }
    for i in 0..m {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * m + k] * b[k];
        }
        b[i] = if a[i * m + i] > 0.0 {
            s / a[i * m + i]
        } else {
            0.0
        };
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        for k in i + 1..m {
            s -= a[k * m + i] * b[k];
        }
        b[i] = if a[i * m + i] > 0.0 {
            s / a[i * m + i]
        } else {
            0.0
        };
    }
    b.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3x3 SPD system solved against its known solution, to rounding
    /// (1e-12 on entries of order 1: a wrong index misses by order 1).
    #[test]
    fn cholesky_solves_a_positive_definite_system() {
        let m = [4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let z = [1.0, -2.0, 0.5];
        let mut b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| m[i * 3 + j] * z[j]).sum())
            .collect();
        let mut a = m;
        assert!(cholesky_solve(&mut a, 3, &mut b));
        for (got, want) in b.iter().zip(z) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
    }

    /// A row dependent on the one before is left out (its unknown zero, the
    /// rest solved as without it), and so is a zero row; an indefinite
    /// matrix is refused.
    #[test]
    fn cholesky_leaves_dependent_rows_out_and_refuses_indefinite_ones() {
        let mut b = [2.0, 2.0, 3.0];
        let mut dependent = [1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 4.0];
        assert!(cholesky_solve(&mut dependent, 3, &mut b));
        assert_eq!(b, [2.0, 0.0, 0.75]);
        let mut b = [0.0, 4.0];
        let mut zero_row = [0.0, 0.0, 0.0, 4.0];
        assert!(cholesky_solve(&mut zero_row, 2, &mut b));
        assert_eq!(b, [0.0, 1.0]);
        let mut indefinite = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_solve(&mut indefinite, 2, &mut [1.0, 0.0]));
    }
}
