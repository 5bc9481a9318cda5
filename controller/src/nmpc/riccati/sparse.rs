//! Products with the stage matrices that skip their exact zeros.
//!
//! The model's Jacobians are sparse: nothing depends on the position, heave
//! is decoupled from the horizontal motion and the thrusters split into a
//! horizontal and a vertical group, so an RK4 step's `A_k` has 38 of its 64
//! entries exactly zero and `B_k` 20 of its 48 (more where the active-set
//! Newton holds thrusts at a bound and zeroes their columns; the counts are
//! checked in `model`'s tests). Products with them are most of a Riccati
//! factorisation.
//!
//! The zeros are found at run time (a bit mask of the nonzero rows of each
//! column), so nothing here assumes the model. The sums work on plain column
//! arrays (nalgebra's storage; `stage` lays its intermediates out for them):
//! each forms a whole column of a product at a time (so it vectorises) and sums
//! the remaining terms of every entry in the order nalgebra's dense product
//! sums all of them: ascending `r` for `V M` (`gemm`), and for `U' c`
//! (`tr_mul`, an 8-long dot per entry) the pairs `(u_r c_r + u_{r+4} c_{r+4})`,
//! `r = 0..4`, in turn (a pair with one zero coefficient is summed whole). A
//! skipped term is a zero product, and adding a zero leaves a sum unchanged, so
//! the results are bit-identical to the dense ones (up to the sign of an exact
//! zero, which no later step reads: checked end to end, every `etqmpc dock` CSV
//! is unchanged). A NaN or an infinity counts as nonzero, so a breakdown still
//! shows.

use nalgebra::SMatrix;

/// Bit `i` of entry `j` is set where `m[(i, j)]` is not exactly zero.
pub fn column_masks<const C: usize>(m: &SMatrix<f64, 8, C>) -> [u8; C] {
    let mut masks = [0u8; C];
    for (j, mask) in masks.iter_mut().enumerate() {
        // Branch-free: the pattern is data, not control flow.
        for (i, v) in m.column(j).iter().enumerate() {
            *mask |= u8::from(*v != 0.0) << i;
        }
    }
    masks
}

/// `sum_r c_r v_r` over the columns `v_r` of `v` and the set bits of `mask`,
/// in ascending `r`: a column of nalgebra's `V C` (`c` a column of `C`), with
/// the terms of the zero coefficients left out. A test of each bit, not a loop
/// over the set ones: the pattern is the same at every stage, and the Case I
/// ETQMPC run takes 1.8 % fewer instructions so (callgrind).
#[inline(always)]
pub fn combine<const L: usize>(v: &[[f64; L]; 8], c: &[f64; 8], mask: u8) -> [f64; L] {
    let mut out = [0.0; L];
    for r in 0..8 {
        if mask & (1 << r) != 0 {
            let cr = c[r];
            for i in 0..L {
                out[i] += v[r][i] * cr;
            }
        }
    }
    out
}

/// The same sum, `sum_r c_r v_r` over the set bits of `mask`, in the order of
/// nalgebra's 8-long dot product (the pairs `r, r + 4` first, then the four
/// pairs in turn). Entry `i` is then bit for bit `u_i . c` for the vector `u_i`
/// that `v` holds as its row `i`: one call gives all of `U' c` (nalgebra's
/// `U.tr_mul(c)` with `U = v'`), the pairs of two zero coefficients left out.
/// A pair with one is summed whole (its zero product changes no sum), for one
/// test per pair instead of four cases: 1.1 % fewer instructions of the run.
#[inline(always)]
pub fn combine_pairs<const L: usize>(v: &[[f64; L]; 8], c: &[f64; 8], mask: u8) -> [f64; L] {
    let mut out = [0.0; L];
    for r in 0..4 {
        if mask & (0x11 << r) != 0 {
            let (cl, ch) = (c[r], c[r + 4]);
            for i in 0..L {
                out[i] += v[r][i] * cl + v[r + 4][i] * ch;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dense matrix with the entries `zero` picks set to zero, some of them -0.
    fn sparse_matrix<const R: usize, const C: usize>(
        seed: usize,
        zero: impl Fn(usize, usize) -> bool,
    ) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|i, j| match (zero(i, j), (i + j) % 3) {
            (true, 0) => -0.0,
            (true, _) => 0.0,
            _ => ((i * 5 + j * 3 + seed) as f64 * 0.61).sin() * 10f64.powi((i % 4) as i32),
        })
    }

    /// The model's pattern (heave rows and columns apart, position columns
    /// unit) and others, the last with a whole column zero.
    fn patterns() -> [Box<dyn Fn(usize, usize) -> bool>; 4] {
        let heave = |i: usize| i == 2 || i == 6;
        [
            Box::new(move |i, j| (heave(i) != heave(j) || j < 2) && i != j),
            Box::new(|i, j| (i + 2 * j) % 3 == 0),
            Box::new(|_, j| j == 4),
            Box::new(|_, _| false),
        ]
    }

    /// `combine` or `combine_pairs`: one column of a product.
    type ColumnSum<const L: usize> = fn(&[[f64; L]; 8], &[f64; 8], u8) -> [f64; L];

    /// The product whose column `j` is `sum(v, m_j, mask_j)`: `V M` from
    /// `combine`, `U' M` from `combine_pairs` on `v = U'`.
    fn by_columns<const L: usize, const C: usize>(
        v: &SMatrix<f64, L, 8>,
        m: &SMatrix<f64, 8, C>,
        sum: ColumnSum<L>,
    ) -> SMatrix<f64, L, C> {
        let masks = column_masks(m);
        let cols = std::array::from_fn(|j| sum(&v.data.0, &m.data.0[j], masks[j]));
        SMatrix::from_data(nalgebra::ArrayStorage(cols))
    }

    fn mul<const L: usize, const C: usize>(
        v: &SMatrix<f64, L, 8>,
        m: &SMatrix<f64, 8, C>,
    ) -> SMatrix<f64, L, C> {
        by_columns(v, m, combine)
    }

    fn tr_mul<const L: usize, const C: usize>(
        u_t: &SMatrix<f64, L, 8>,
        m: &SMatrix<f64, 8, C>,
    ) -> SMatrix<f64, L, C> {
        by_columns(u_t, m, combine_pairs)
    }

    // Exact equality throughout: bit-identity is the module's whole point.
    #[test]
    fn products_equal_nalgebras_dense_ones_exactly() {
        for (n, zero) in patterns().iter().enumerate() {
            let a: SMatrix<f64, 8, 8> = sparse_matrix(n, zero);
            let b: SMatrix<f64, 8, 6> = sparse_matrix(n + 1, zero);
            let p: SMatrix<f64, 8, 8> = sparse_matrix(7, |_, _| false);
            let u6: SMatrix<f64, 8, 6> = sparse_matrix(9, |_, _| false);
            assert_eq!(mul(&p, &a), p * a);
            assert_eq!(mul(&p, &b), p * b);
            assert_eq!(tr_mul(&p.transpose(), &a), p.tr_mul(&a));
            assert_eq!(tr_mul(&p.transpose(), &b), p.tr_mul(&b));
            assert_eq!(tr_mul(&u6.transpose(), &a), u6.tr_mul(&a));
        }
    }

    #[test]
    fn masks_mark_nonzeros_and_keep_non_finite_entries() {
        let mut a = SMatrix::<f64, 8, 8>::identity();
        a[(6, 0)] = -0.0;
        a[(3, 1)] = f64::NAN;
        a[(5, 2)] = f64::INFINITY;
        assert_eq!(column_masks(&a)[..4], [1, 0b1010, 0b10_0100, 0b1000]);
        let p = SMatrix::<f64, 8, 8>::from_element(1.0);
        let pa = mul(&p, &a);
        assert!(pa.column(1).iter().all(|v| v.is_nan()));
        assert!(pa.column(2).iter().all(|v| v.is_infinite()));
    }
}
