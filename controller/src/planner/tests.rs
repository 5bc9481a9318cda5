//! Unit tests of the docking planner, mostly on SPEC §9's Case I scenario.

use super::*;
use nalgebra::{SMatrix, SVector};
use std::f64::consts::{FRAC_PI_3, PI};

fn case_i() -> (PlannerSettings, State, DockMotion) {
    (
        PlannerSettings::default(),
        State::zeros(),
        DockMotion::default(),
    )
}

fn case_i_plan() -> DockingPlan {
    let (s, x0, dock) = case_i();
    DockingPlan::plan(&s, &x0, &dock).expect("Case I is feasible")
}

fn assert_close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tol {tol})");
}

/// Boundary conditions of `Gamma_e` at 0 for a UUV at `x0`.
fn start_offsets(x0: &State, dock: &DockMotion) -> [[f64; 4]; 4] {
    let pose = dock.pose_at(0.0);
    let vd = dock.ned_velocity();
    let vu = yaw_rotation(x0[PSI]) * Vector3::new(x0[U], x0[V], x0[W]);
    [
        [
            pose[0] - x0[X],
            pose[1] - x0[Y],
            pose[2] - x0[Z],
            wrap_angle(pose[3] - x0[PSI]),
        ],
        [vd[0] - vu[0], vd[1] - vu[1], vd[2] - vu[2], -x0[R]],
        [0.0; 4],
        [0.0; 4],
    ]
}

#[test]
fn boundary_conditions_hold() {
    // 1e-9 absolute (the brief's figure): the equality projection makes them hold
    // to round-off; a wrong T^-k scale or sign in a boundary row is O(1) off.
    let (s, x0, dock) = case_i();
    let plan = case_i_plan();
    let start = start_offsets(&x0, &dock);
    for (k, start_k) in start.iter().enumerate() {
        let e0 = plan.offset(0.0, k);
        let e1 = plan.offset(s.td, k);
        for d in 0..4 {
            assert_close(e0[d], start_k[d], 1e-9, &format!("Gamma_e^({k})(0)[{d}]"));
            assert_close(e1[d], 0.0, 1e-9, &format!("Gamma_e^({k})(Td)[{d}]"));
        }
    }
}

#[test]
fn joints_are_c3() {
    // 1e-7: C3 rows hold to round-off; a dropped continuity row leaves O(0.01..1)
    // jumps. Derivatives of both segments are evaluated directly at the joint.
    let plan = case_i_plan();
    let t = plan.td() / 3.0;
    for seg in 0..2 {
        for d in 0..4 {
            let left = plan.control_points(d, seg);
            let right = plan.control_points(d, seg + 1);
            for k in 0..4 {
                let a = bezier::eval_derivative(left, k, t, 1.0);
                let b = bezier::eval_derivative(right, k, t, 0.0);
                assert_close(a, b, 1e-7, &format!("joint {seg}, dof {d}, derivative {k}"));
            }
        }
    }
}

/// Largest |rate| and |acceleration| of the reference on a 1 ms grid, per DOF.
fn peaks(plan: &DockingPlan) -> ([f64; 4], [f64; 4]) {
    let (mut v, mut a) = ([0.0_f64; 4], [0.0_f64; 4]);
    let steps = (plan.td() / 1e-3).round() as usize;
    for i in 0..=steps {
        let t = i as f64 * 1e-3;
        let p1 = plan.pose_derivative(t, 1);
        let p2 = plan.pose_derivative(t, 2);
        for d in 0..4 {
            v[d] = v[d].max(p1[d].abs());
            a[d] = a[d].max(p2[d].abs());
        }
    }
    (v, a)
}

#[test]
fn bounds_hold_on_a_dense_grid() {
    // 1 ms grid, 1e-9 slack: the convex-hull rows guarantee the bounds everywhere,
    // so any excess beyond round-off is a wrong hull row (scale or sign of the
    // dock rate). A shorter Td makes the bounds active, so the test is not vacuous.
    for td in [15.0, 9.5] {
        let (mut s, x0, dock) = case_i();
        s.td = td;
        let plan = DockingPlan::plan(&s, &x0, &dock).unwrap();
        let (v, a) = peaks(&plan);
        for d in 0..3 {
            assert!(v[d] <= s.v_max + 1e-9, "td {td}: |rate {d}| = {}", v[d]);
            assert!(a[d] <= s.a_max + 1e-9, "td {td}: |acc {d}| = {}", a[d]);
        }
        assert!(
            v[3] <= s.psi_rate_max + 1e-9,
            "td {td}: |psi rate| = {}",
            v[3]
        );
        assert!(
            a[3] <= s.psi_acc_max + 1e-9,
            "td {td}: |psi acc| = {}",
            a[3]
        );
        if td == 9.5 {
            // Within 10 % of a bound: the constraints shape this plan.
            assert!(v[0] > 0.9 * s.v_max || a[0] > 0.9 * s.a_max, "{v:?} {a:?}");
        }
    }
}

/// Snap cost of the unique degree-7 polynomial on [0, td] with value and
/// derivatives 1..3 given at both ends (monomial basis, 8x8 Hermite system).
fn single_polynomial_snap(start: [f64; 4], end: [f64; 4], td: f64) -> f64 {
    let fall = |k: usize, j: usize| -> f64 { ((k - j + 1)..=k).map(|v| v as f64).product() };
    let mut m = SMatrix::<f64, 8, 8>::zeros();
    let mut rhs = SVector::<f64, 8>::zeros();
    for j in 0..4 {
        // p^(j)(0) = j! a_j; p^(j)(td) = sum_k k!/(k-j)! a_k td^(k-j).
        m[(j, j)] = fall(j, j);
        rhs[j] = start[j];
        for k in j..8 {
            m[(4 + j, k)] = fall(k, j) * td.powi((k - j) as i32);
        }
        rhs[4 + j] = end[j];
    }
    let a = m.lu().solve(&rhs).expect("Hermite system is regular");
    // p''''(t) = sum_{k>=4} k!/(k-4)! a_k t^(k-4); integrate the square exactly.
    let mut cost = 0.0;
    for k in 4..8 {
        for l in 4..8 {
            let e = (k + l - 7) as i32;
            cost += fall(k, 4) * fall(l, 4) * a[k] * a[l] * td.powi(e) / e as f64;
        }
    }
    cost
}

#[test]
fn snap_cost_beats_the_single_polynomial() {
    // Three segments contain the single degree-7 polynomial, so their optimum is
    // no worse: relative 1e-9 slack for the solver. With one segment the plan *is*
    // that polynomial: 1e-6 relative catches a wrong T^-7 scale or Gram matrix.
    // (The one-segment hull of Case I's polynomial is outside the default bounds,
    // which are conservative on a single hull, so that plan relaxes them.)
    let (s, x0, dock) = case_i();
    let start = start_offsets(&x0, &dock);
    let plan = case_i_plan();
    let one = PlannerSettings {
        segments: 1,
        v_max: 100.0,
        a_max: 100.0,
        psi_rate_max: 100.0,
        psi_acc_max: 100.0,
        ..s.clone()
    };
    let single_plan = DockingPlan::plan(&one, &x0, &dock).unwrap();
    for d in 0..4 {
        let bc = start.map(|row| row[d]);
        let single = single_polynomial_snap(bc, [0.0; 4], s.td);
        let got = plan.snap_cost_per_dof()[d];
        assert!(
            got <= single * (1.0 + 1e-9) + 1e-15,
            "dof {d}: {got} > {single}"
        );
        let one_seg = single_plan.snap_cost_per_dof()[d];
        assert!(
            (one_seg - single).abs() <= 1e-6 * single + 1e-15,
            "dof {d}: {one_seg} vs {single}"
        );
    }
    assert!(plan.snap_cost() > 0.0);
}

#[test]
fn case_i_starts_at_the_uuv_and_ends_on_the_dock() {
    // 1e-9: boundary conditions are exact up to round-off; a wrong sign in
    // Gamma_d = Gamma_m - Gamma_e or a missed rotation in eq. 17 is O(0.1..10) off.
    let (s, x0, dock) = case_i();
    let plan = case_i_plan();
    let start = plan.reference(0.0);
    for i in 0..8 {
        assert_close(start[i], x0[i], 1e-9, &format!("X_d(0)[{i}]"));
    }
    let end = plan.reference(s.td);
    let pose = dock.pose_at(s.td);
    let expect = [pose[0], pose[1], pose[2], pose[3], 0.5, 0.0, 0.0, 0.0];
    for i in 0..8 {
        assert_close(end[i], expect[i], 1e-9, &format!("X_d(Td)[{i}]"));
    }
    // Dock at Td: [8, 4, 3] + 15 * 0.5 [cos pi/3, sin pi/3, 0].
    assert_close(pose[0], 11.75, 1e-12, "dock x(Td)");
    assert_close(
        pose[1],
        4.0 + 7.5 * (3.0_f64).sqrt() / 2.0,
        1e-12,
        "dock y(Td)",
    );
}

#[test]
fn starts_at_a_moving_uuv() {
    // The start velocity rows use R(psi0) [u0, v0, w0] and r0: X_d(0) = X(0) to
    // 1e-9 catches a transposed rotation or a dropped yaw rate.
    let (s, _, dock) = case_i();
    let x0 = State::from([1.0, -0.5, 0.5, 0.3, 0.4, 0.1, -0.05, 0.05]);
    let plan = DockingPlan::plan(&s, &x0, &dock).unwrap();
    let start = plan.reference(0.0);
    for i in 0..8 {
        assert_close(start[i], x0[i], 1e-9, &format!("X_d(0)[{i}]"));
    }
    let d0 = plan.reference_derivative(0.0);
    // Gamma_d''(0) = 0, so the body-velocity derivative is r [v, -u, 0].
    assert_close(d0[U], x0[R] * x0[V], 1e-9, "udot_d(0)");
    assert_close(d0[V], -x0[R] * x0[U], 1e-9, "vdot_d(0)");
}

#[test]
fn rides_with_the_dock_after_td() {
    // After Td the offset is exactly zero: 1e-12 (round-off of pose_at only).
    let (_, _, dock) = case_i();
    let plan = case_i_plan();
    let vel = dock.ned_velocity();
    for t in [15.0 + 1e-6, 16.0, 20.0, 100.0] {
        let xd = plan.reference(t);
        let pose = dock.pose_at(t);
        let expect = [pose[0], pose[1], pose[2], pose[3], 0.5, 0.0, 0.0, 0.0];
        for i in 0..8 {
            assert_close(xd[i], expect[i], 1e-12, &format!("X_d({t})[{i}]"));
        }
        let dxd = plan.reference_derivative(t);
        let expect = [vel[0], vel[1], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        for i in 0..8 {
            assert_close(dxd[i], expect[i], 1e-12, &format!("dX_d({t})[{i}]"));
        }
        assert_eq!(plan.offset(t, 0), [0.0; 4]);
    }
}

#[test]
fn reference_derivative_matches_finite_differences() {
    // Central differences, h = 1e-5: truncation ~1e-10, round-off ~1e-10, so a
    // relative 1e-6 bound is loose for the truth and tight against a missing
    // r [v, -u, 0] term (O(0.01..0.1) here).
    let (s, _, dock) = case_i();
    let x0 = State::from([1.0, -0.5, 0.5, 0.3, 0.4, 0.1, -0.05, 0.05]);
    let plan = DockingPlan::plan(&s, &x0, &dock).unwrap();
    let h = 1e-5;
    let mut t = 0.01;
    while t < s.td - 0.01 {
        let fd = (plan.reference(t + h) - plan.reference(t - h)) / (2.0 * h);
        let exact = plan.reference_derivative(t);
        for i in 0..8 {
            let tol = 1e-6 * (1.0 + exact[i].abs());
            assert_close(fd[i], exact[i], tol, &format!("dX_d({t})[{i}]"));
        }
        t += 0.137;
    }
}

#[test]
fn time_before_zero_is_clamped_and_nan_propagates() {
    let plan = case_i_plan();
    assert_eq!(plan.reference(-1.0), plan.reference(0.0));
    assert_eq!(
        plan.reference_derivative(-1.0),
        plan.reference_derivative(0.0)
    );
    assert!(plan.reference(f64::NAN).iter().any(|v| v.is_nan()));
}

#[test]
fn infeasible_docking_time_is_an_error() {
    let (mut s, x0, dock) = case_i();
    // 3 s: x must move 8.75 m at <= 2 m/s; the pre-check names td and v_max.
    s.td = 3.0;
    match DockingPlan::plan(&s, &x0, &dock) {
        Err(Error::Infeasible(m)) => assert!(m.contains("td") && m.contains("v_max"), "{m}"),
        other => panic!("expected Infeasible, got {other:?}"),
    }
    // 5 s passes the travel check (9.25 m < 10 m) but not the acceleration
    // bound: the QP itself reports infeasibility.
    s.td = 5.0;
    match DockingPlan::plan(&s, &x0, &dock) {
        Err(Error::Infeasible(m)) => {
            assert!(m.contains("td") && m.contains("a_max"), "{m}")
        }
        other => panic!("expected Infeasible, got {other:?}"),
    }
    // A UUV already faster than v_max.
    s.td = 15.0;
    let x0 = State::from([0.0, 0.0, 0.0, 0.0, 2.5, 0.0, 0.0, 0.0]);
    match DockingPlan::plan(&s, &x0, &dock) {
        Err(Error::Infeasible(m)) => assert!(m.contains("initial") && m.contains("v_max"), "{m}"),
        other => panic!("expected Infeasible, got {other:?}"),
    }
}

#[test]
fn invalid_settings_name_the_field() {
    let field_of = |s: &PlannerSettings| s.validate().unwrap_err().field;
    let base = PlannerSettings::default();
    assert!(base.validate().is_ok());
    let cases: Vec<(PlannerSettings, &str)> = vec![
        (
            PlannerSettings {
                degree: 6,
                ..base.clone()
            },
            "degree",
        ),
        (
            PlannerSettings {
                degree: 16,
                ..base.clone()
            },
            "degree",
        ),
        (
            PlannerSettings {
                segments: 0,
                ..base.clone()
            },
            "segments",
        ),
        (
            PlannerSettings {
                td: -1.0,
                ..base.clone()
            },
            "td",
        ),
        (
            PlannerSettings {
                v_max: 0.0,
                ..base.clone()
            },
            "v_max",
        ),
        (
            PlannerSettings {
                psi_rate_max: f64::NAN,
                ..base.clone()
            },
            "psi_rate_max",
        ),
        (
            PlannerSettings {
                a_max: -1.0,
                ..base.clone()
            },
            "a_max",
        ),
        (
            PlannerSettings {
                psi_acc_max: 0.0,
                ..base.clone()
            },
            "psi_acc_max",
        ),
        (
            PlannerSettings {
                corridors: Some(vec![]),
                ..base.clone()
            },
            "corridors",
        ),
    ];
    for (s, field) in &cases {
        assert_eq!(field_of(s), *field);
    }
    let wide = Corridor {
        lower: [f64::NEG_INFINITY; 4],
        upper: [f64::INFINITY; 4],
    };
    let mut bad = wide.clone();
    bad.lower[2] = 1.0;
    bad.upper[2] = 0.0;
    let s = PlannerSettings {
        corridors: Some(vec![wide.clone(), bad, wide]),
        ..base.clone()
    };
    assert_eq!(field_of(&s), "corridors[1].lower[2]");
    // The messages state the range; plan() passes the error through.
    let e = cases[0].0.validate().unwrap_err();
    assert!(e.message.contains("[7, 15]"), "{}", e.message);
    match DockingPlan::plan(&cases[3].0, &State::zeros(), &DockMotion::default()) {
        Err(Error::Config(e)) => assert_eq!(e.field, "td"),
        other => panic!("expected Config error, got {other:?}"),
    }
    let dock = DockMotion {
        u: f64::INFINITY,
        ..Default::default()
    };
    match DockingPlan::plan(&base, &State::zeros(), &dock) {
        Err(Error::Config(e)) => assert_eq!(e.field, "dock.u"),
        other => panic!("expected Config error, got {other:?}"),
    }
}

#[test]
fn settings_load_from_toml_with_defaults() {
    let s: PlannerSettings = toml::from_str("td = 12.0").unwrap();
    assert_eq!(
        s,
        PlannerSettings {
            td: 12.0,
            ..Default::default()
        }
    );
    assert!(toml::from_str::<PlannerSettings>("tdd = 12.0").is_err());
    let s: PlannerSettings = toml::from_str(
        "segments = 1\n[[corridors]]\nlower = [-1.0, -1.0, -1.0, -4.0]\nupper = [20.0, 20.0, 5.0, 4.0]\n",
    )
    .unwrap();
    assert!(s.validate().is_ok());
    let d: DockMotion = toml::from_str("u = 1.0").unwrap();
    assert_eq!(d.pose0, DockMotion::default().pose0);
}

#[test]
fn heading_plus_two_pi_gives_the_same_plan() {
    // 1e-9 on a 10 ms grid: the only difference is the round-off of wrap_angle;
    // an unwrapped heading gives a 2 pi offset in psi_d and a different plan.
    let (s, x0, dock) = case_i();
    let plan = case_i_plan();
    for turns in [1.0, -1.0, 3.0] {
        let mut other = dock.clone();
        other.pose0[3] = FRAC_PI_3 + 2.0 * PI * turns;
        let plan2 = DockingPlan::plan(&s, &x0, &other).unwrap();
        for i in 0..=2000 {
            let t = i as f64 * 0.01;
            let (a, b) = (plan.reference(t), plan2.reference(t));
            assert!((a - b).amax() < 1e-9, "turns {turns}, t {t}: {a} vs {b}");
        }
    }
}

#[test]
fn corridors_are_respected_or_reported() {
    // Case I's free y reference is at 1.39 m at t = 5 s (end of
    // segment 0); a box y_d <= 1 m on segment 0 must bind: the curve stays
    // inside (convex hull, 1e-9 slack on a 1 ms grid) and the y snap cost rises.
    let (mut s, x0, dock) = case_i();
    let free_plan = case_i_plan();
    assert!(
        free_plan.pose_derivative(5.0, 0)[1] > 1.2,
        "the box would not bind"
    );
    let free = Corridor {
        lower: [f64::NEG_INFINITY; 4],
        upper: [f64::INFINITY; 4],
    };
    let mut boxed = free.clone();
    boxed.upper[1] = 1.0;
    s.corridors = Some(vec![boxed, free.clone(), free.clone()]);
    let plan = DockingPlan::plan(&s, &x0, &dock).unwrap();
    for i in 0..=5000 {
        let y = plan.pose_derivative(i as f64 * 1e-3, 0)[1];
        assert!(y <= 1.0 + 1e-9, "y_d = {y}");
    }
    assert!(plan.snap_cost_per_dof()[1] > 1.01 * free_plan.snap_cost_per_dof()[1]);
    // A box that excludes the start is infeasible and says so.
    let mut away = free.clone();
    away.lower[0] = 1.0;
    s.corridors = Some(vec![away, free.clone(), free]);
    match DockingPlan::plan(&s, &x0, &dock) {
        Err(Error::Infeasible(m)) => assert!(m.contains("corridors"), "{m}"),
        other => panic!("expected Infeasible, got {other:?}"),
    }
}

#[test]
fn case_i_summary_is_plausible() {
    // Straight-line distance between (0,0,0) and the dock at Td, exact to 1e-9;
    // the path is at least that long; peak speed within the per-axis bounds.
    let plan = case_i_plan();
    let sum = plan.summary();
    let end = DockMotion::default().pose_at(15.0);
    let dist = (end[0] * end[0] + end[1] * end[1] + end[2] * end[2]).sqrt();
    assert_close(sum.straight_line_distance, dist, 1e-9, "distance");
    assert!(sum.path_length >= dist - 1e-9);
    assert!(sum.peak_speed > 0.5 && sum.peak_speed <= 2.0 * 3.0_f64.sqrt());
    assert!((0.0..=15.0).contains(&sum.peak_speed_time));
    assert_close(sum.duration, 15.0, 0.0, "duration");
}
