//! Bezier curves on a segment of duration `T` (SPEC §4, paper eqs. 12-14).
//!
//! A segment is `p(t) = sum_i c_i b_i^n(s)`, `s = (t - t0) / T` in `[0, 1]`, with
//! the Bernstein basis `b_i^n(s) = C(n, i) s^i (1 - s)^(n - i)`. Time derivatives
//! scale as `d^k/dt^k = T^-k d^k/ds^k`, and the k-th `s`-derivative is again a
//! Bezier curve, of degree `n - k`, whose control points are
//! `n!/(n-k)! * Delta^k c_i` (forward differences).
//!
//! Evaluation ([`eval`], [`eval_derivative`]) works on stack arrays and never
//! allocates, so it may run in the control loop; the degree is bounded by
//! [`MAX_DEGREE`]. Passing more than `MAX_DEGREE + 1` control points is API misuse
//! and panics.

use nalgebra::DMatrix;

/// Largest supported degree (the evaluators use stack arrays of this size + 1).
pub const MAX_DEGREE: usize = 15;

/// Binomial coefficient `C(n, k)` as a float (0 for `k > n`); exact for the
/// small arguments used here (`n <= 2 * MAX_DEGREE`).
pub fn binomial(n: usize, k: usize) -> f64 {
    if k > n {
        return 0.0;
    }
    let k = k.min(n - k);
    let mut c: u64 = 1;
    for i in 0..k {
        // c * (n - i) / (i + 1) stays integral at every step.
        c = c * (n - i) as u64 / (i as u64 + 1);
    }
    c as f64
}

/// Falling factorial `n! / (n - k)!` (0 for `k > n`).
pub fn falling_factorial(n: usize, k: usize) -> f64 {
    if k > n {
        return 0.0;
    }
    ((n - k + 1)..=n).map(|v| v as f64).product()
}

/// Coefficient of `c_{i+l}` in the k-th forward difference `Delta^k c_i`:
/// `(-1)^(k-l) C(k, l)`, `l = 0..=k`.
pub fn difference_coefficient(k: usize, l: usize) -> f64 {
    let sign = if (k - l) % 2 == 0 { 1.0 } else { -1.0 };
    sign * binomial(k, l)
}

/// Bernstein polynomial `b_i^n(s)`.
pub fn bernstein(n: usize, i: usize, s: f64) -> f64 {
    if i > n {
        return 0.0;
    }
    binomial(n, i) * s.powi(i as i32) * (1.0 - s).powi((n - i) as i32)
}

fn check_len(len: usize) {
    assert!(
        (1..=MAX_DEGREE + 1).contains(&len),
        "a Bezier segment needs 1..={} control points, got {len}",
        MAX_DEGREE + 1
    );
}

/// Value of the Bezier curve with control points `ctrl` at `s` (de Casteljau).
pub fn eval(ctrl: &[f64], s: f64) -> f64 {
    check_len(ctrl.len());
    let mut w = [0.0; MAX_DEGREE + 1];
    let len = ctrl.len();
    w[..len].copy_from_slice(ctrl);
    de_casteljau(&mut w[..len], s)
}

/// In-place de Casteljau on a scratch slice; returns the value at `s`.
fn de_casteljau(w: &mut [f64], s: f64) -> f64 {
    let len = w.len();
    let a = 1.0 - s;
    for level in 1..len {
        for i in 0..(len - level) {
            w[i] = a * w[i] + s * w[i + 1];
        }
    }
    w[0]
}

/// k-th time derivative, at local parameter `s`, of the segment with control
/// points `ctrl` and duration `duration` (k = 0 gives the value). Zero when `k`
/// exceeds the degree.
pub fn eval_derivative(ctrl: &[f64], k: usize, duration: f64, s: f64) -> f64 {
    check_len(ctrl.len());
    let n = ctrl.len() - 1;
    if k > n {
        return 0.0;
    }
    let mut w = [0.0; MAX_DEGREE + 1];
    w[..=n].copy_from_slice(ctrl);
    for level in 1..=k {
        for i in 0..=(n - level) {
            w[i] = w[i + 1] - w[i];
        }
    }
    let scale = falling_factorial(n, k) / duration.powi(k as i32);
    scale * de_casteljau(&mut w[..=(n - k)], s)
}

/// Control points of the time derivative (the hodograph): degree `n - 1`,
/// `n / T * (c_{i+1} - c_i)`. Allocates; meant for plan time.
pub fn derivative_points(ctrl: &[f64], duration: f64) -> Vec<f64> {
    let n = ctrl.len().saturating_sub(1);
    ctrl.windows(2)
        .map(|w| n as f64 * (w[1] - w[0]) / duration)
        .collect()
}

/// Gram matrix of the degree-`p` Bernstein basis on `[0, 1]`:
/// `G_ij = int b_i^p b_j^p ds = C(p,i) C(p,j) / ((2p+1) C(2p, i+j))`.
pub fn bernstein_gram(p: usize) -> DMatrix<f64> {
    DMatrix::from_fn(p + 1, p + 1, |i, j| {
        binomial(p, i) * binomial(p, j) / ((2 * p + 1) as f64 * binomial(2 * p, i + j))
    })
}

/// Hessian `H` (size `(n+1) x (n+1)`) of `int_0^T (d^k p / dt^k)^2 dt = c^T H c`
/// for a degree-`n` segment of duration `T`. Exact:
/// `H = T^(1-2k) (n!/(n-k)!)^2 D_k^T G_(n-k) D_k`, `D_k` the k-th difference
/// operator. Zero when `k > n`.
pub fn derivative_cost_hessian(n: usize, k: usize, duration: f64) -> DMatrix<f64> {
    if k > n {
        return DMatrix::zeros(n + 1, n + 1);
    }
    let p = n - k;
    let d = DMatrix::from_fn(p + 1, n + 1, |i, j| {
        if j >= i && j - i <= k {
            difference_coefficient(k, j - i)
        } else {
            0.0
        }
    });
    let scale = falling_factorial(n, k).powi(2) * duration.powi(1 - 2 * k as i32);
    d.transpose() * bernstein_gram(p) * d * scale
}

/// Snap-cost Hessian of one segment: [`derivative_cost_hessian`] with `k = 4`
/// (scales as `T^-7`).
pub fn snap_hessian(n: usize, duration: f64) -> DMatrix<f64> {
    derivative_cost_hessian(n, 4, duration)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Control points of `s^k` in the degree-`n` Bernstein basis: `C(i,k)/C(n,k)`.
    fn monomial(n: usize, k: usize) -> Vec<f64> {
        (0..=n).map(|i| binomial(i, k) / binomial(n, k)).collect()
    }

    #[test]
    fn binomials_and_factorials() {
        assert_eq!(binomial(7, 3), 35.0);
        assert_eq!(binomial(30, 15), 155_117_520.0);
        assert_eq!(binomial(3, 4), 0.0);
        assert_eq!(falling_factorial(7, 4), 840.0);
        assert_eq!(falling_factorial(7, 0), 1.0);
        assert_eq!(difference_coefficient(3, 0), -1.0);
        assert_eq!(difference_coefficient(3, 1), 3.0);
    }

    #[test]
    fn basis_is_a_partition_of_unity_and_eval_matches_it() {
        // 1e-14: pure round-off; a wrong binomial or exponent is O(1) off.
        let ctrl = [0.3, -1.0, 2.0, 0.5, 4.0, -2.0, 1.0, 0.0];
        for s in [0.0, 0.1, 0.37, 0.5, 0.93, 1.0] {
            let sum: f64 = (0..=7).map(|i| bernstein(7, i, s)).sum();
            assert!((sum - 1.0).abs() < 1e-14);
            let direct: f64 = (0..=7).map(|i| ctrl[i] * bernstein(7, i, s)).sum();
            assert!((eval(&ctrl, s) - direct).abs() < 1e-13);
        }
    }

    #[test]
    fn derivatives_of_a_monomial_are_exact() {
        // p(t) = (t/T)^5 on a segment of T = 2.5 s: d^k/dt^k = 5!/(5-k)! t^(5-k) / T^5.
        // 1e-12 relative: round-off only; a missing T^-k factor is off by >= 2.5x.
        let t_seg: f64 = 2.5;
        let ctrl = monomial(7, 5);
        for s in [0.0, 0.2, 0.6, 1.0] {
            let t = s * t_seg;
            for k in 0..=7 {
                let exact = if k <= 5 {
                    falling_factorial(5, k) * t.powi(5 - k as i32) / t_seg.powi(5)
                } else {
                    0.0
                };
                let got = eval_derivative(&ctrl, k, t_seg, s);
                assert!(
                    (got - exact).abs() <= 1e-12 * (1.0 + exact.abs()),
                    "k={k} s={s}: {got} vs {exact}"
                );
            }
        }
        // The hodograph evaluates to the first derivative.
        let hodo = derivative_points(&ctrl, t_seg);
        assert_eq!(hodo.len(), 7);
        assert!((eval(&hodo, 0.6) - eval_derivative(&ctrl, 1, t_seg, 0.6)).abs() < 1e-14);
    }

    #[test]
    fn gram_matches_quadrature() {
        // Composite Simpson with 2000 panels is exact to ~1e-13 for degree-10 products.
        let p = 5;
        let g = bernstein_gram(p);
        let panels = 2000;
        for i in 0..=p {
            for j in 0..=p {
                let f = |s: f64| bernstein(p, i, s) * bernstein(p, j, s);
                let h = 1.0 / panels as f64;
                let mut acc = f(0.0) + f(1.0);
                for q in 1..panels {
                    acc += f(q as f64 * h) * if q % 2 == 1 { 4.0 } else { 2.0 };
                }
                let quad = acc * h / 3.0;
                assert!((g[(i, j)] - quad).abs() < 1e-12, "G[{i},{j}]");
            }
        }
    }

    #[test]
    fn snap_hessian_of_a_monomial_is_exact() {
        // p = (t/T)^5: p'''' = 120 t / T^5, int_0^T p''''^2 dt = 4800 T^-7.
        // 1e-12 relative: a T^-8 (missing ds = dt/T) would be off by a factor T.
        for t_seg in [0.5, 1.0, 5.0] {
            let c = nalgebra::DVector::from_vec(monomial(7, 5));
            let h = snap_hessian(7, t_seg);
            let cost = (c.transpose() * &h * &c)[(0, 0)];
            let exact = 4800.0 * t_seg.powi(-7);
            assert!(
                (cost - exact).abs() <= 1e-12 * exact,
                "T={t_seg}: {cost} vs {exact}"
            );
            assert!((&h - h.transpose()).norm() <= 1e-12 * h.norm());
        }
        // Cubic content has zero snap.
        let c = nalgebra::DVector::from_vec(monomial(7, 3));
        let h = snap_hessian(7, 1.0);
        assert!((c.transpose() * &h * &c)[(0, 0)].abs() < 1e-9);
    }
}
