//! Products of the stage matrices with one vector, over their column arrays.
//!
//! The Riccati passes and the residuals take five of these per stage, three
//! or four times an interior-point iteration. nalgebra's generic `M * x` and
//! `M.tr_mul(x)` walk strided views with bounds of a general storage: about
//! 115 instructions for an 8x6 `tr_mul` (callgrind), where the arithmetic is
//! 48 products; over the arrays the Case I ETQMPC run takes 1.5 % fewer
//! instructions (9.19e8 to 9.05e8). Each function here sums every entry in
//! the order the nalgebra product it replaces does, so the results are bit for
//! bit the same (tests):
//! - `M x` (`gemv`): `y = m_0 x_0`, then `m_j x_j` added for ascending `j`;
//! - `M' x` for 8-long columns (nalgebra's unrolled `dot`): the pairs
//!   `m_r x_r + m_{r+4} x_{r+4}` added to zero in ascending `r`;
//! - `M' x` for 6-long columns (`dot` below its unrolled length): the products
//!   added to zero one by one, which is `M x` over `M'` stored as columns.

use nalgebra::{SMatrix, SVector};

/// `m x`, as nalgebra's `m * x` sums it.
#[inline(always)]
pub fn mul<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
    x: &SVector<f64, C>,
) -> SVector<f64, R> {
    let (cols, x) = (&m.data.0, &x.data.0[0]);
    let mut y = [0.0; R];
    for i in 0..R {
        y[i] = cols[0][i] * x[0];
    }
    for j in 1..C {
        for i in 0..R {
            y[i] += cols[j][i] * x[j];
        }
    }
    SVector::from_array_storage(nalgebra::ArrayStorage([y]))
}

/// `m' x` for a matrix of 8-long columns, as nalgebra's `m.tr_mul(x)` sums it.
#[inline(always)]
pub fn tr_mul8<const C: usize>(m: &SMatrix<f64, 8, C>, x: &SVector<f64, 8>) -> SVector<f64, C> {
    let (cols, x) = (&m.data.0, &x.data.0[0]);
    let mut y = [0.0; C];
    for (yj, col) in y.iter_mut().zip(cols) {
        let mut pairs = [0.0; 4];
        for r in 0..4 {
            pairs[r] = col[r] * x[r] + col[r + 4] * x[r + 4];
        }
        *yj = (((0.0 + pairs[0]) + pairs[1]) + pairs[2]) + pairs[3];
    }
    SVector::from_array_storage(nalgebra::ArrayStorage([y]))
}

/// `m' x` for a matrix of 6-long columns, from `m_t = m'`, as nalgebra's
/// `m.tr_mul(x)` sums it (the products of each column added one by one).
#[inline(always)]
pub fn tr_mul6<const C: usize>(m_t: &SMatrix<f64, C, 6>, x: &SVector<f64, 6>) -> SVector<f64, C> {
    let (cols, x) = (&m_t.data.0, &x.data.0[0]);
    let mut y = [0.0; C];
    for r in 0..6 {
        for i in 0..C {
            y[i] += cols[r][i] * x[r];
        }
    }
    SVector::from_array_storage(nalgebra::ArrayStorage([y]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Entries over eight decades and of both signs, some exact zeros (of
    /// both signs): sums in another order would round differently.
    fn matrix<const R: usize, const C: usize>(seed: usize) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|i, j| match (i * C + j + seed) % 7 {
            0 => 0.0,
            3 => -0.0,
            k => ((i * 5 + j * 3 + seed) as f64 * 0.61).sin() * 10f64.powi(k as i32 - 3),
        })
    }

    /// Bit for bit, the sign of a zero included.
    fn same_bits<const R: usize>(ours: &SVector<f64, R>, theirs: &SVector<f64, R>) {
        for (o, t) in ours.iter().zip(theirs.iter()) {
            assert_eq!(o.to_bits(), t.to_bits(), "{ours} against {theirs}");
        }
    }

    // Exact equality: bit-identity with nalgebra is the module's whole point
    // (the closed-loop results depend on every bit of the Riccati passes).
    #[test]
    fn products_equal_nalgebras_exactly() {
        for seed in 0..20 {
            let a: SMatrix<f64, 8, 8> = matrix(seed);
            let b: SMatrix<f64, 8, 6> = matrix(seed + 1);
            let g: SMatrix<f64, 6, 8> = matrix(seed + 2);
            let x: SVector<f64, 8> = matrix(seed + 3);
            let u: SVector<f64, 6> = matrix(seed + 4);
            same_bits(&mul(&a, &x), &(a * x));
            same_bits(&mul(&b, &u), &(b * u));
            same_bits(&mul(&g, &x), &(g * x));
            same_bits(&tr_mul8(&a, &x), &a.tr_mul(&x));
            same_bits(&tr_mul8(&b, &x), &b.tr_mul(&x));
            same_bits(&tr_mul6(&g.transpose(), &u), &g.tr_mul(&u));
        }
    }
}
