use super::*;

fn rng(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

fn random_point(seed: &mut u64) -> (State, Thrust) {
    let mut s = |scale: f64| (2.0 * rng(seed) - 1.0) * scale;
    let x = State::from_column_slice(&[
        s(20.0),
        s(20.0),
        s(10.0),
        s(4.0),
        s(2.5),
        s(2.0),
        s(2.0),
        s(1.0),
    ]);
    let u = Thrust::from_fn(|_, _| s(500.0));
    (x, u)
}

/// Relative agreement of an analytic Jacobian column with central differences.
/// Step 1e-6 on O(1) states gives a truncation error ~1e-12 and round-off
/// ~1e-10 relative to the entries; the |s|s kinks are avoided because a random
/// velocity is never within 1e-6 of 0. 1e-6 would catch any wrong coefficient.
fn assert_close(analytic: f64, numeric: f64, scale: f64, what: &str) {
    let err = (analytic - numeric).abs() / scale.max(1e-3);
    assert!(err < 1e-6, "{what}: analytic {analytic} numeric {numeric}");
}

/// Column `j` of the Jacobian of `g` at `v`, by a central difference of step `h`.
fn central_difference<const D: usize>(
    g: impl Fn(&SVector<f64, D>) -> State,
    v: &SVector<f64, D>,
    j: usize,
    h: f64,
) -> State {
    let (mut vp, mut vm) = (*v, *v);
    vp[j] += h;
    vm[j] -= h;
    (g(&vp) - g(&vm)) / (2.0 * h)
}

#[test]
fn continuous_jacobians_match_finite_differences() {
    let m = Uuv::default();
    let zero = Wrench::zeros();
    let mut seed = 7;
    for _ in 0..100 {
        let (x, u) = random_point(&mut seed);
        let a = m.jacobian_x(&x);
        let b = m.jacobian_u();
        let scale = a.amax().max(b.amax());
        for j in 0..8 {
            let d = central_difference(|x| m.f(x, &u, &zero), &x, j, 1e-6);
            for i in 0..8 {
                assert_close(a[(i, j)], d[i], scale, &format!("A[{i},{j}]"));
            }
        }
        for j in 0..6 {
            let d = central_difference(|u| m.f(&x, u, &zero), &u, j, 1e-3);
            for i in 0..8 {
                assert_close(b[(i, j)], d[i], scale, &format!("B[{i},{j}]"));
            }
        }
    }
}

#[test]
fn rk4_jacobians_match_finite_differences() {
    let m = Uuv::default();
    let tau_d = Wrench::new(50.0, -30.0, 20.0, 5.0);
    let mut seed = 11;
    for _ in 0..100 {
        let (x, u) = random_point(&mut seed);
        let h = 0.01;
        let (_, ax, bu) = m.rk4_with_jacobians(&x, &u, &tau_d, h);
        let scale = 1.0;
        for j in 0..8 {
            let d = central_difference(|x| m.rk4(x, &u, &tau_d, h), &x, j, 1e-6);
            for i in 0..8 {
                assert_close(ax[(i, j)], d[i], scale, &format!("Ad[{i},{j}]"));
            }
        }
        for j in 0..6 {
            let d = central_difference(|u| m.rk4(&x, u, &tau_d, h), &u, j, 1e-3);
            // Bd entries are ~1e-4 (h / M); scale by that so 1e-6 stays relative.
            for i in 0..8 {
                assert_close(bu[(i, j)], d[i], bu.amax(), &format!("Bd[{i},{j}]"));
            }
        }
        let (xn, _, _) = m.rk4_with_jacobians(&x, &u, &tau_d, h);
        assert_eq!(xn, m.rk4(&x, &u, &tau_d, h));
    }
}

/// `rk4_vjp` is the transposed Jacobians' product: against
/// `rk4_with_jacobians` at random points and cotangents, to 1e-13 of the
/// product's size (the two sum in different orders; a dropped stage or a
/// wrong stage weight is off by 1e-3 and more of it).
#[test]
fn rk4_vjp_equals_the_transposed_jacobians() {
    let m = Uuv::default();
    let tau_d = Wrench::new(50.0, -30.0, 20.0, 5.0);
    let mut seed = 17;
    for _ in 0..100 {
        let (x, u) = random_point(&mut seed);
        let v = State::from_fn(|i, _| (2.0 * rng(&mut seed) - 1.0) * 10f64.powi((i % 4) as i32));
        let (_, ax, bu) = m.rk4_with_jacobians(&x, &u, &tau_d, 0.01);
        let (xv, uv) = m.rk4_vjp(&x, &u, &tau_d, 0.01, &v);
        let (ex, eu) = (ax.tr_mul(&v), bu.tr_mul(&v));
        assert!((xv - ex).amax() <= 1e-13 * ex.amax(), "{xv} {ex}");
        assert!((uv - eu).amax() <= 1e-13 * eu.amax(), "{uv} {eu}");
    }
}

/// `jacobian_mul` rests on df/dX's position columns being zero, and gives
/// exactly `a * m`: the closed-loop results depend on every bit of the
/// Jacobians (a different order of summation fails this).
#[test]
fn jacobian_products_equal_the_dense_ones_exactly() {
    let m = Uuv::default();
    let mut seed = 3;
    for _ in 0..100 {
        let (x, _) = random_point(&mut seed);
        let a = m.jacobian_x(&x);
        assert!(a.fixed_columns::<3>(X).iter().all(|v| *v == 0.0));
        let mut entry = |i: usize| (2.0 * rng(&mut seed) - 1.0) * 10f64.powi((i % 5) as i32);
        let m8 = StateJacobian::from_fn(|i, j| entry(i + j));
        let m6 = InputJacobian::from_fn(|i, j| entry(i + 2 * j));
        assert_eq!(jacobian_mul(&a, &m8), a * m8);
        assert_eq!(jacobian_mul(&a, &m6), a * m6);
    }
}

/// An RK4 step's Jacobians have the exact zeros that the Riccati
/// factorisation skips (`nmpc::riccati::sparse`): nothing depends on the position,
/// heave is decoupled, the thrusters split into two groups.
#[test]
fn rk4_jacobians_have_the_structural_zeros() {
    let m = Uuv::default();
    let tau_d = Wrench::new(50.0, -30.0, 20.0, 5.0);
    let mut seed = 5;
    for _ in 0..100 {
        let (x, u) = random_point(&mut seed);
        let (_, ax, bu) = m.rk4_with_jacobians(&x, &u, &tau_d, 0.01);
        assert_eq!(ax.iter().filter(|v| **v == 0.0).count(), 38);
        assert_eq!(bu.iter().filter(|v| **v == 0.0).count(), 20);
    }
}

/// Simulate 60 s under a constant generalised force; the slowest channel
/// (heave, no linear damping) has a time constant below 3 s at these forces,
/// so the transient has decayed by far more than 1e-6.
fn steady_speed(axis: usize, force: f64) -> f64 {
    let m = Uuv::default();
    let mut tau = Wrench::zeros();
    tau[axis] = force;
    let mut x = State::zeros();
    for _ in 0..6000 {
        x = m.rk4_tau(&x, &tau, 0.01);
    }
    x[4 + axis]
}

#[test]
fn steady_speeds_match_damping_roots() {
    let p = ModelParams::default();
    let lin = p.linear_damping();
    let quad = p.quadratic_damping();
    for axis in 0..4 {
        let forces: &[f64] = if axis == 3 {
            &[10.0, 50.0, 100.0]
        } else {
            &[100.0, 500.0, 1000.0]
        };
        for &f in forces {
            // Positive root of lin s + quad s^2 = f.
            let root = (-lin[axis] + (lin[axis].powi(2) + 4.0 * quad[axis] * f).sqrt())
                / (2.0 * quad[axis]);
            let s = steady_speed(axis, f);
            assert!((s - root).abs() < 1e-6, "axis {axis} F {f}: {s} vs {root}");
        }
    }
}

#[test]
fn kinetic_energy_never_increases_unforced() {
    let m = Uuv::default();
    let mut seed = 3;
    for _ in 0..20 {
        let (mut x, _) = random_point(&mut seed);
        let mut e = m.kinetic_energy(&x);
        for _ in 0..2000 {
            x = m.rk4_tau(&x, &Wrench::zeros(), 0.01);
            let e2 = m.kinetic_energy(&x);
            // C(nu) is skew and D >= 0, so dE/dt = -nu' D nu <= 0; RK4 adds
            // O(h^5) error, far below the 1e-12 J allowance.
            assert!(e2 <= e + 1e-12, "energy rose {e} -> {e2}");
            e = e2;
        }
    }
}

#[test]
fn inertia_matches_spec() {
    let m = Uuv::default().inertia();
    for (a, b) in m.iter().zip([283.6, 593.2, 499.0, 29.0]) {
        assert!((a - b).abs() < 1e-9);
    }
}

#[test]
fn invalid_params_name_field() {
    let p = ModelParams {
        mass: 0.0,
        ..Default::default()
    };
    assert_eq!(p.validate().unwrap_err().field, "mass");
    let p = ModelParams {
        y_vv: -1.0,
        ..Default::default()
    };
    assert_eq!(p.validate().unwrap_err().field, "y_vv");
    let p = ModelParams {
        x_udot: 200.0,
        ..Default::default()
    };
    assert_eq!(p.validate().unwrap_err().field, "x_udot");
    let toml_err = serde_json::from_str::<ModelParams>(r#"{"mas": 3}"#).unwrap_err();
    assert!(toml_err.to_string().contains("mas"));
}
