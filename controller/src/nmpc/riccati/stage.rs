//! One stage of the backward Riccati recursion, over plain column arrays.
//!
//! The stage reads `P_{k+1}`, `A_k`, `B_k` where they are kept and writes `P_k`,
//! the gain and the Cholesky factor in place; every intermediate is a fixed
//! array on the stack, laid out for the product that reads it (the products
//! that are read transposed are formed transposed). Written with nalgebra
//! expressions, each product returned a fresh matrix that was transposed or
//! negated through nalgebra's element iterators and then copied into the
//! cache: the same numbers at 8 % more instructions of the whole Case I
//! ETQMPC run (callgrind, 9.96e8 against 9.19e8; docs/performance.md). The
//! sums skip the exact zeros of `A_k` and `B_k` (`sparse`) and add every
//! entry's terms in the order of the nalgebra product they replace, so the
//! factors are bit for bit those of the dense recursion (`engine`'s test
//! `factor_equals_the_dense_recursion_exactly`).

use super::chol6::Chol6;
use super::sparse::{combine, combine_pairs};
use super::{Mat6, Mat68, Mat8, Mat86};
use crate::model::State;
use crate::thrusters::Thrust;

/// The stage's data: `P_{k+1}`, `A_k`, `B_k` (thrust scaled), their column
/// masks (`sparse::column_masks`) and the condensed diagonals `R`, `Q` of
/// `R + B' P B` and of the cost-to-go.
pub struct Stage<'a> {
    pub p: &'a Mat8,
    pub a: &'a Mat8,
    pub b: &'a Mat86,
    pub mask_a: &'a [u8; 8],
    pub mask_b: &'a [u8; 6],
    pub r: &'a Thrust,
    pub q: &'a State,
}

/// What the stage writes: the factor `L` of `R + B' P B`, the gain
/// `K = -(R + B' P B)^-1 B' P A` and `K'`, and, where given, the cost-to-go
/// `P_k = sym(Q + A' P A + (B' P A)' K)` (none at the first stage).
pub struct Factors<'a> {
    pub chol: &'a mut Chol6,
    pub gain: &'a mut Mat68,
    pub gain_t: &'a mut Mat86,
    pub p: Option<&'a mut Mat8>,
}

impl Stage<'_> {
    /// Factor the stage into `out`; false if `R + B' P B` is not positive
    /// definite (then the factor is meaningless and the rest as it was).
    pub fn factor(&self, out: Factors<'_>) -> bool {
        let (pc, ac, bc) = (&self.p.data.0, &self.a.data.0, &self.b.data.0);
        let (ma, mb) = (self.mask_a, self.mask_b);
        // `(P B)'` as the columns `combine_pairs` reads: `pbt[r][j] = (P B)[(r, j)]`.
        let mut pbt = [[0.0; 6]; 8];
        for j in 0..6 {
            let col = combine(pc, &bc[j], mb[j]);
            for i in 0..8 {
                pbt[i][j] = col[i];
            }
        }
        // `R + B' P B`, the lower triangle (all the factor reads), row by row.
        let mut huu = Mat6::zeros();
        for i in 0..6 {
            let row = combine_pairs(&pbt, &bc[i], mb[i]);
            for j in 0..=i {
                huu[(i, j)] = row[j];
            }
            huu[(i, i)] += self.r[i];
        }
        // `B' P A`, column by column.
        let mut hux = Mat68::zeros();
        for j in 0..8 {
            hux.data.0[j] = combine_pairs(&pbt, &ac[j], ma[j]);
        }
        if !out.chol.refactor(&huu) {
            return false;
        }
        out.chol.solve_neg_into(&hux, out.gain, out.gain_t);
        if let Some(p_out) = out.p {
            self.cost_to_go(&hux, out.gain_t, p_out);
        }
        true
    }

    /// `P_k = sym(Q + A' P A + hux' K)`, as `(A' P A + K' hux)'` was summed
    /// with nalgebra: `K' hux` a dense product (column `j` over ascending `r`
    /// of row `r` of `K` times `hux[(r, j)]`), then `A' P A`'s column `j`
    /// added to it, `Q` on the diagonal, the whole symmetrised.
    fn cost_to_go(&self, hux: &Mat68, gain_t: &Mat86, p_out: &mut Mat8) {
        let (pc, ac, ma) = (&self.p.data.0, &self.a.data.0, self.mask_a);
        // `(P A)'` as the columns `combine_pairs` reads: `pat[r][l] = (P A)[(r, l)]`.
        let mut pat = [[0.0; 8]; 8];
        for l in 0..8 {
            let col = combine(pc, &ac[l], ma[l]);
            for i in 0..8 {
                pat[i][l] = col[i];
            }
        }
        // Row `r` of `K` is column `r` of `K'`, contiguous.
        let (g, hx) = (&gain_t.data.0, &hux.data.0);
        let mut pk = [[0.0; 8]; 8];
        for j in 0..8 {
            let mut col = [0.0; 8];
            for l in 0..8 {
                col[l] = g[0][l] * hx[j][0];
            }
            for r in 1..6 {
                let h = hx[j][r];
                for l in 0..8 {
                    col[l] += g[r][l] * h;
                }
            }
            let apa = combine_pairs(&pat, &ac[j], ma[j]);
            for l in 0..8 {
                col[l] += apa[l];
            }
            col[j] += self.q[j];
            pk[j] = col;
        }
        let out = &mut p_out.data.0;
        for j in 0..8 {
            for i in 0..8 {
                out[j][i] = (pk[j][i] + pk[i][j]) * 0.5;
            }
        }
    }
}
