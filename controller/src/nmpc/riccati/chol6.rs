//! Cholesky factorisation `H = L L'` of the 6x6 stage Hessians and the solves
//! with it, written out over fixed-size arrays: the recursion factors one such
//! matrix per stage and solves with it four times per interior-point iteration,
//! and nalgebra's general `Cholesky::solve` (column loops over a generic storage)
//! took a fifth of the solver's time at N = 5. The solve with many right-hand
//! sides (the gains) runs row by row over all of them at once, so the chain of
//! dependent steps of a triangular solve is paid once, not per column; each
//! column sees the same operations in the same order as a solve of its own.

use super::Mat6;
use nalgebra::SMatrix;

/// `L` of `H = L L'`, row-major lower triangle.
#[derive(Debug, Clone, Copy)]
pub struct Chol6 {
    l: [[f64; 6]; 6],
}

impl Default for Chol6 {
    fn default() -> Self {
        let mut l = [[0.0; 6]; 6];
        (0..6).for_each(|i| l[i][i] = 1.0);
        Self { l }
    }
}

/// The factor of a symmetric positive definite `h` (its lower triangle is
/// read); `None` if a pivot is not positive and finite.
#[cfg(test)]
pub fn factor(h: &Mat6) -> Option<Chol6> {
    let mut c = Chol6::default();
    c.refactor(h).then_some(c)
}

impl Chol6 {
    /// Factor `h` in place (its lower triangle is read; the factor is written
    /// where it is kept, not returned and copied); false, the factor then
    /// meaningless, if a pivot is not positive and finite.
    // Index loops: the textbook's, over rows and columns of one triangle.
    #[allow(clippy::needless_range_loop)]
    pub fn refactor(&mut self, h: &Mat6) -> bool {
        let l = &mut self.l;
        // Checked once at the end, not per pivot (a branch per pivot was 1.3 % of
        // the Case I run's instructions): after a pivot that fails the numbers
        // are meaningless, and the factor is refused.
        let mut definite = true;
        for j in 0..6 {
            let mut d = h[(j, j)];
            for k in 0..j {
                d -= l[j][k] * l[j][k];
            }
            definite &= d > 0.0 && d.is_finite();
            let ljj = d.sqrt();
            l[j][j] = ljj;
            for i in j + 1..6 {
                let mut v = h[(i, j)];
                for k in 0..j {
                    v -= l[i][k] * l[j][k];
                }
                l[i][j] = v / ljj;
            }
        }
        definite
    }

    /// `H^-1 b` for `C` right-hand sides (one: a vector); the solver takes
    /// `solve_neg_into`, the tests compare both with nalgebra through this.
    #[cfg(test)]
    pub fn solve<const C: usize>(&self, b: &SMatrix<f64, 6, C>) -> SMatrix<f64, 6, C> {
        let x = self.solve_rows(b);
        SMatrix::from_fn(|i, c| x[i][c])
    }

    /// `-H^-1 b` into `out` and its transpose into `out_t` (the gains): the
    /// numbers of `-solve(b)` without a negation through nalgebra's element
    /// iterators, which cost the factorisation more than the solve itself
    /// (callgrind).
    pub fn solve_neg_into<const C: usize>(
        &self,
        b: &SMatrix<f64, 6, C>,
        out: &mut SMatrix<f64, 6, C>,
        out_t: &mut SMatrix<f64, C, 6>,
    ) {
        let x = self.solve_rows(b);
        for (i, row) in x.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                out_t.data.0[i][c] = -v;
                out.data.0[c][i] = -v;
            }
        }
    }

    /// `-H^-1 b` for one right-hand side (the feedforward).
    pub fn solve_neg(&self, b: &SMatrix<f64, 6, 1>) -> SMatrix<f64, 6, 1> {
        let x = self.solve_rows(b);
        SMatrix::from_fn(|i, _| -x[i][0])
    }

    /// The solution row by row: each step updates a whole row of the
    /// right-hand sides (independent lanes), so the dependent chain is paid once.
    fn solve_rows<const C: usize>(&self, b: &SMatrix<f64, 6, C>) -> [[f64; C]; 6] {
        let l = &self.l;
        let mut x = [[0.0; C]; 6];
        for i in 0..6 {
            let mut row = [0.0; C];
            for (c, r) in row.iter_mut().enumerate() {
                *r = b[(i, c)];
            }
            for k in 0..i {
                let lik = l[i][k];
                for c in 0..C {
                    row[c] -= lik * x[k][c];
                }
            }
            for r in row.iter_mut() {
                *r /= l[i][i];
            }
            x[i] = row;
        }
        for i in (0..6).rev() {
            let mut row = x[i];
            for k in i + 1..6 {
                let lki = l[k][i];
                for c in 0..C {
                    row[c] -= lki * x[k][c];
                }
            }
            for r in row.iter_mut() {
                *r /= l[i][i];
            }
            x[i] = row;
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SMatrix;

    #[test]
    fn solves_agree_with_nalgebra() {
        let m = Mat6::from_fn(|i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
        let h = m * m.transpose() + Mat6::identity() * 1e-3;
        let c = factor(&h).unwrap();
        let l = Mat6::from_fn(|i, j| c.l[i][j]);
        // Exact identities up to rounding on O(1) data with cond(h) ~ 1e4.
        assert!((l * l.transpose() - h).amax() < 1e-12);
        let b = SMatrix::<f64, 6, 8>::from_fn(|i, j| (i as f64 - j as f64 * 0.5).cos());
        let x = c.solve(&b);
        assert!((h * x - b).amax() < 1e-9);
        let reference = h.cholesky().unwrap().solve(&b);
        assert!((x - reference).amax() < 1e-9 * reference.amax());
        // One right-hand side: the same numbers as a column of the many.
        let x3 = c.solve(&b.column(3).into_owned());
        assert!((x3 - x.column(3)).amax() < 1e-12 * reference.amax());
        // The negated solve: exactly the negation of the solve.
        let (mut neg, mut neg_t) = (SMatrix::<f64, 6, 8>::zeros(), SMatrix::zeros());
        c.solve_neg_into(&b, &mut neg, &mut neg_t);
        assert_eq!(neg, -x);
        assert_eq!(neg_t, -x.transpose());
        assert_eq!(c.solve_neg(&b.column(3).into_owned()), -x3);
    }

    #[test]
    fn rejects_matrices_that_are_not_positive_definite() {
        let mut h = Mat6::identity();
        h[(3, 3)] = -1e-12;
        assert!(factor(&h).is_none());
        h[(3, 3)] = f64::NAN;
        assert!(factor(&h).is_none());
    }
}
