//! Cholesky factorisation `H = L L'` of the 6x6 stage Hessians and the solves
//! with it, written out over fixed-size arrays: the recursion factors one such
//! matrix per stage and solves with it four times per interior-point iteration,
//! and nalgebra's general `Cholesky::solve` (column loops over a generic storage)
//! took a fifth of the solver's time at N = 5.

use super::Mat6;
use nalgebra::SMatrix;

/// The lower factor `L` of a symmetric positive definite `h` (its lower
/// triangle is read); `None` if a pivot is not positive and finite.
pub fn factor(h: &Mat6) -> Option<Mat6> {
    let mut l = Mat6::zeros();
    for j in 0..6 {
        let mut d = h[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let ljj = d.sqrt();
        l[(j, j)] = ljj;
        for i in j + 1..6 {
            let mut v = h[(i, j)];
            for k in 0..j {
                v -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = v / ljj;
        }
    }
    Some(l)
}

/// `H^-1 b` column by column, with `L` from [`factor`].
pub fn solve<const C: usize>(l: &Mat6, b: &SMatrix<f64, 6, C>) -> SMatrix<f64, 6, C> {
    let mut x = *b;
    for c in 0..C {
        // L y = b, then L' x = y.
        for i in 0..6 {
            let mut v = x[(i, c)];
            for k in 0..i {
                v -= l[(i, k)] * x[(k, c)];
            }
            x[(i, c)] = v / l[(i, i)];
        }
        for i in (0..6).rev() {
            let mut v = x[(i, c)];
            for k in i + 1..6 {
                v -= l[(k, i)] * x[(k, c)];
            }
            x[(i, c)] = v / l[(i, i)];
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SMatrix;

    #[test]
    fn solves_agree_with_nalgebra() {
        let m = Mat6::from_fn(|i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
        let h = m * m.transpose() + Mat6::identity() * 1e-3;
        let l = factor(&h).unwrap();
        // Exact identities up to rounding on O(1) data with cond(h) ~ 1e4.
        assert!((l * l.transpose() - h).amax() < 1e-12);
        let b = SMatrix::<f64, 6, 8>::from_fn(|i, j| (i as f64 - j as f64 * 0.5).cos());
        let x = solve(&l, &b);
        assert!((h * x - b).amax() < 1e-9);
        let reference = h.cholesky().unwrap().solve(&b);
        assert!((x - reference).amax() < 1e-9 * reference.amax());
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
