use super::super::{chol6, sparse, Mat8};
use super::*;
use crate::model::Uuv;
use crate::nmpc::settings::NmpcSettings;

/// `factor` on the model's own (sparse) stage matrices gives exactly the
/// numbers of the dense recursion it replaces: the closed-loop results
/// depend on every bit of them.
#[test]
fn factor_equals_the_dense_recursion_exactly() {
    let n = 12;
    let settings = NmpcSettings {
        horizon: n,
        ..Default::default()
    };
    let model = Uuv::default();
    let mut d = QpData::new(&settings);
    let mut c = RiccatiCache::new(n);
    let wave = |i: usize, s: f64| (i as f64 * s).sin();
    for k in 0..n {
        let x = State::from_fn(|i, _| {
            wave(8 * k + i, 0.7) * [20.0, 20.0, 5.0, 3.0, 2.0, 1.5, 1.0, 0.8][i]
        });
        let u = Thrust::from_fn(|i, _| 400.0 * wave(6 * k + i, 1.3));
        let (_, a, b) = model.rk4_with_jacobians(&x, &u, &Default::default(), 0.01);
        d.a[k] = a;
        c.b[k] = b * 400.0;
        // A thrust held at a bound by the active-set Newton: its column is zero.
        if k % 3 == 1 {
            c.b[k].column_mut(k % 6).fill(0.0);
        }
        c.mask_a[k] = sparse::column_masks(&d.a[k]);
        c.mask_b[k] = sparse::column_masks(&c.b[k]);
        c.r_red[k] = Thrust::from_fn(|i, _| 1.0 + wave(k + i, 2.1).abs());
        c.q_red[k] = State::from_fn(|i, _| 10.0 + 1e3 * wave(k + i, 0.9).abs());
    }
    let g = Mat8::from_fn(|i, j| wave(i * 8 + j, 0.37));
    c.p_mat[n] = g * g.transpose() * 1e4 + Mat8::identity();
    assert!(c.factor(&d));
    let mut p = c.p_mat[n];
    for k in (0..n).rev() {
        // The recursion as it was written with nalgebra's dense products.
        let (a, b) = (&d.a[k], &c.b[k]);
        let pb = p * b;
        let mut huu = b.tr_mul(&pb);
        for i in 0..6 {
            huu[(i, i)] += c.r_red[k][i];
        }
        let hux = pb.tr_mul(a);
        let gain = -chol6::factor(&huu).unwrap().solve(&hux);
        assert_eq!(c.gain[k], gain, "gain at stage {k}");
        if k >= 1 {
            let mut pk = a.tr_mul(&(p * a)) + hux.tr_mul(&gain);
            for i in 0..8 {
                pk[(i, i)] += c.q_red[k][i];
            }
            p = (pk + pk.transpose()) * 0.5;
            assert_eq!(c.p_mat[k], p, "cost-to-go at stage {k}");
        }
    }
}
