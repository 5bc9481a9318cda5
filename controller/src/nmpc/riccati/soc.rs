//! The second-order cone `K = {(t, w) : ||w|| <= t}` of dimension 9: Jordan
//! algebra, Nesterov-Todd scaling and the step to its boundary.
//!
//! NT scaling (Vandenberghe, "The CVXOPT linear and quadratic cone program
//! solvers", sec. 4.2): for `s, z` in the interior, `W = eta H(wb)` with the
//! hyperbolic rotation `H(w) = [w0 w1'; w1 I + w1 w1' / (1 + w0)]`, `wb' J wb = 1`,
//! satisfies `W z = W^-1 s = lambda`; `W^-1 = H(J wb) / eta`.

use super::{Mat9, Vec9};

/// `s0^2 - ||s1||^2`.
fn jnorm2(s: &Vec9) -> f64 {
    s[0] * s[0] - s.fixed_rows::<8>(1).norm_squared()
}

/// Smallest eigenvalue `s0 - ||s1||` (> 0 in the interior).
pub fn min_eig(s: &Vec9) -> f64 {
    s[0] - s.fixed_rows::<8>(1).norm()
}

/// Raise `s0` so that the smallest eigenvalue is at least `floor`.
pub fn lift(s: &mut Vec9, floor: f64) {
    let m = min_eig(s);
    if m < floor {
        s[0] += floor - m;
    }
}

/// Jordan product `u o v = (u'v, u0 v1 + v0 u1)`.
pub fn jordan(u: &Vec9, v: &Vec9) -> Vec9 {
    let mut r = v.clone_owned() * u[0] + u * v[0];
    r[0] = u.dot(v);
    r
}

/// Solve `l o a = r` for `a` (`l` in the interior).
pub fn jordan_solve(l: &Vec9, r: &Vec9) -> Vec9 {
    let det = jnorm2(l);
    let l1 = l.fixed_rows::<8>(1);
    let a0 = (l[0] * r[0] - l1.dot(&r.fixed_rows::<8>(1))) / det;
    let mut a = Vec9::zeros();
    a[0] = a0;
    let a1 = (r.fixed_rows::<8>(1) - l1 * a0) / l[0];
    a.fixed_rows_mut::<8>(1).copy_from(&a1);
    a
}

/// `H(w)` for `w' J w = 1`.
fn rotation(w: &Vec9) -> Mat9 {
    let mut h = Mat9::identity();
    let w1 = w.fixed_rows::<8>(1);
    h[(0, 0)] = w[0];
    let outer = w1 * w1.transpose() / (1.0 + w[0]);
    for i in 0..8 {
        h[(0, 1 + i)] = w1[i];
        h[(1 + i, 0)] = w1[i];
        for j in 0..8 {
            h[(1 + i, 1 + j)] += outer[(i, j)];
        }
    }
    h
}

/// NT scaling `(W, W^-1)` of interior `s`, `z`; `None` if either is not interior.
pub fn nt_scaling(s: &Vec9, z: &Vec9) -> Option<(Mat9, Mat9)> {
    let (ns, nz) = (jnorm2(s), jnorm2(z));
    if !(ns > 0.0 && nz > 0.0 && s[0] > 0.0 && z[0] > 0.0) {
        return None;
    }
    let (ns, nz) = (ns.sqrt(), nz.sqrt());
    let sb = s / ns;
    let zb = z / nz;
    let gamma = (0.5 * (1.0 + sb.dot(&zb))).sqrt();
    let mut jz = zb;
    jz.fixed_rows_mut::<8>(1).neg_mut();
    let mut wb = (sb + jz) / (2.0 * gamma);
    let eta = (ns / nz).sqrt();
    let w = rotation(&wb) * eta;
    wb.fixed_rows_mut::<8>(1).neg_mut();
    let w_inv = rotation(&wb) / eta;
    Some((w, w_inv))
}

/// Largest `a >= 0` (capped at `cap`) with `v + a d` in the cone, `v` interior.
pub fn max_step(v: &Vec9, d: &Vec9, cap: f64) -> f64 {
    let a = jnorm2(d);
    let b = 2.0 * (v[0] * d[0] - v.fixed_rows::<8>(1).dot(&d.fixed_rows::<8>(1)));
    let c = jnorm2(v).max(0.0);
    // Smallest positive root of a t^2 + b t + c (c > 0: the path starts inside).
    let mut t = cap;
    if a.abs() <= 1e-14 * (b.abs() + c) {
        if b < 0.0 {
            t = t.min(-c / b);
        }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            let q = -0.5 * (b + b.signum() * disc.sqrt());
            for root in [q / a, c / q] {
                if root > 0.0 && root.is_finite() {
                    t = t.min(root);
                }
            }
        }
    }
    if d[0] < 0.0 {
        t = t.min(-v[0] / d[0]);
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn interior(seed: f64) -> Vec9 {
        let mut v = Vec9::from_fn(|i, _| ((i as f64 + 1.0) * seed).sin());
        v[0] = v.fixed_rows::<8>(1).norm() + 0.3 + seed.cos().abs();
        v
    }

    #[test]
    fn nt_scaling_maps_z_and_s_to_one_point() {
        for k in 1..20 {
            let s = interior(0.37 * k as f64);
            let z = interior(1.91 * k as f64 + 0.5);
            let (w, w_inv) = nt_scaling(&s, &z).unwrap();
            let (l1, l2) = (w * z, w_inv * s);
            // Exact identities of the NT point; 1e-12 is rounding on O(1) data.
            assert!((l1 - l2).amax() < 1e-12, "{l1} {l2}");
            assert!((w * w_inv - Mat9::identity()).amax() < 1e-12);
            assert!((w - w.transpose()).amax() < 1e-12);
        }
    }

    #[test]
    fn jordan_solve_inverts_the_product() {
        let l = interior(0.7);
        let a = Vec9::from_fn(|i, _| (i as f64 * 0.3).cos());
        let r = jordan(&l, &a);
        assert!((jordan_solve(&l, &r) - a).amax() < 1e-12);
    }

    #[test]
    fn max_step_lands_on_the_boundary() {
        let v = interior(0.4);
        let d = Vec9::from_fn(|i, _| if i == 0 { -1.0 } else { 0.2 * i as f64 });
        let t = max_step(&v, &d, 1e9);
        assert!(min_eig(&(v + d * t)).abs() < 1e-10, "{t}");
        assert!(min_eig(&(v + d * (0.99 * t))) > 0.0);
        // A direction into the cone is unbounded.
        assert_eq!(max_step(&v, &interior(0.9), 7.0), 7.0);
    }
}
