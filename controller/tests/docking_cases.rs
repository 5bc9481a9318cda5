//! The paper's two docking cases on its configuration (SPEC §9): what issue #3
//! requires of each controller. Thresholds are the issue's; each comment says
//! why the bound is tight enough to catch a regression.

use controller::docking::ControllerKind;
use controller::scenario::{Run, Scenario};

fn run(case: u8, kind: ControllerKind, exact: bool) -> Run {
    Scenario::case(case).unwrap().run(kind, exact).unwrap()
}

fn pos_mse(r: &Run) -> f64 {
    r.metrics.mse_position_mean
}

/// Quantized absolute feedback (1 cm steps 10 m from the origin) sets a floor of
/// about 1 cm; 3 cm / 10 cm/s leave room for that floor and nothing more (an
/// undocked run ends metres away, a late one tens of cm).
fn assert_docked(r: &Run) {
    let m = &r.metrics;
    assert!(
        m.final_position_error < 0.03,
        "{}: final position error {}",
        r.label(),
        m.final_position_error
    );
    assert!(
        m.final_velocity_error < 0.10,
        "{}: final velocity error {}",
        r.label(),
        m.final_velocity_error
    );
    assert!(
        m.max_abs_thrust <= 500.0,
        "{}: thrust {}",
        r.label(),
        m.max_abs_thrust
    );
}

#[test]
fn case_one() {
    let et = run(1, ControllerKind::Etqmpc, false);
    let mpc = run(1, ControllerKind::Mpc, false);
    assert_docked(&et);
    assert_docked(&mpc);
    assert_eq!(et.metrics.solver_failures, 0);
    assert_eq!(mpc.metrics.solver_failures, 0);
    assert_eq!(mpc.metrics.solves, 2000);
    // The trigger saves at least half the solves (measured: about 740 of 2000).
    assert!(
        et.metrics.solves <= 1000,
        "etqmpc solves {}",
        et.metrics.solves
    );
    // ... at no more than twice periodic MPC's position MSE (measured: 1.1x).
    assert!(
        pos_mse(&et) <= 2.0 * pos_mse(&mpc),
        "{} vs {}",
        pos_mse(&et),
        pos_mse(&mpc)
    );
    // Exact feedback on an exact model: sub-millimetre docking.
    let mpc_exact = run(1, ControllerKind::Mpc, true);
    assert!(mpc_exact.metrics.final_position_error < 1e-3);
    assert_eq!(mpc_exact.metrics.solver_failures, 0);
    let bsc_exact = run(1, ControllerKind::Bsc, true);
    assert!(bsc_exact.metrics.final_position_error < 1e-3);
    assert!(bsc_exact.metrics.max_abs_thrust <= 500.0);
}

#[test]
fn case_two() {
    let et = run(2, ControllerKind::Etqmpc, false);
    let mpc = run(2, ControllerKind::Mpc, false);
    assert_docked(&et);
    assert_docked(&mpc);
    // Against the unmodelled current the trigger fires more, still at most 75 %
    // of periodic MPC (measured: about 1370 of 2000).
    assert!(
        et.metrics.solves <= 1500,
        "etqmpc solves {}",
        et.metrics.solves
    );
    assert!(pos_mse(&et) <= 2.0 * pos_mse(&mpc));
    // Backstepping with Kp = Kd = 1e3 holds a steady offset of about 5 cm per
    // axis against the 100 N current (the paper's Table 2 ordering).
    let bsc_exact = run(2, ControllerKind::Bsc, true);
    let off = bsc_exact.metrics.final_position_error;
    assert!(off > 0.05 && off < 0.12, "bsc_exact offset {off}");
    assert!(pos_mse(&bsc_exact) > pos_mse(&et));
    assert!(bsc_exact.metrics.max_abs_thrust <= 500.0);
}

#[test]
fn real_time_iteration_per_event_docks_as_the_converged_sqp() {
    // `nmpc.rti` at the paper's N = 5, in both cases: one QP per solve. Over 16
    // perturbed Case I starts the MSE ratio to the converged SQP's is 0.42-1.59
    // (median 0.88; Case II 0.95-1.05): 2x is past that spread, and an RTI that
    // broke (a wrong step, a plan not rolled out) tracks 5x-1e4x worse, as it does
    // at N = 100 where nothing re-solves an unconverged plan (docs/performance.md).
    for case in [1, 2] {
        let sqp = run(case, ControllerKind::Etqmpc, false);
        let mut s = Scenario::case(case).unwrap();
        s.controller.nmpc.rti = true;
        let rti = s.run(ControllerKind::Etqmpc, false).unwrap();
        assert_docked(&rti);
        assert_eq!(rti.metrics.solver_failures, 0);
        assert!(
            pos_mse(&rti) <= 2.0 * pos_mse(&sqp),
            "case {case}: {} vs {}",
            pos_mse(&rti),
            pos_mse(&sqp)
        );
        // One QP per solve, and the trigger's savings kept (measured: 743 and
        // 1349 solves against 740 and 1344; 10 % is past any draw seen).
        assert_eq!(rti.metrics.sqp_iterations_mean, 1.0);
        assert!(
            rti.metrics.solves as f64 <= 1.1 * sqp.metrics.solves as f64,
            "case {case}: {} solves against {}",
            rti.metrics.solves,
            sqp.metrics.solves
        );
    }
}

#[test]
fn other_quantizer_frames_dock_too() {
    use controller::feedback::QuantFrame;
    for case in [1, 2] {
        for frame in [QuantFrame::DockRelative, QuantFrame::Error] {
            let mut s = Scenario::case(case).unwrap();
            s.controller.feedback.frame = frame;
            let r = s.run(ControllerKind::Etqmpc, false).unwrap();
            // Finer resolution near the dock: these frames dock at least as well.
            assert!(
                r.metrics.final_position_error < 0.03,
                "case {case} {frame:?}: {}",
                r.metrics.final_position_error
            );
            assert!(r.metrics.max_abs_thrust <= 500.0);
        }
    }
}

#[test]
fn runs_are_deterministic() {
    let mut s = Scenario::case(2).unwrap();
    s.duration = 3.0;
    let a = s.run(ControllerKind::Etqmpc, false).unwrap().csv();
    let b = s.run(ControllerKind::Etqmpc, false).unwrap().csv();
    assert_eq!(a, b);
    assert!(a.lines().count() == 301);
}
