//! The Riccati and the Clarabel QP paths in closed loop (issue #6): the same
//! Case I result, and the same SQP solutions at a fixed sequence of states.

mod common;

use common::case_one_plan;
use controller::docking::ControllerKind;
use controller::nmpc::{
    min_horizon_everywhere, Nmpc, NmpcSettings, QpSolverKind, MIN_HORIZON_ALWAYS,
};
use controller::scenario::{Run, Scenario};
use controller::{State, Thrust, Uuv};

fn run(kind: ControllerKind, exact: bool, solver: QpSolverKind) -> Run {
    run_with(kind, exact, solver, false)
}

fn run_with(kind: ControllerKind, exact: bool, solver: QpSolverKind, active_set: bool) -> Run {
    let mut s = Scenario::case(1).unwrap();
    s.controller.nmpc.qp_solver = solver;
    s.controller.nmpc.qp_active_set = active_set;
    s.run(kind, exact).unwrap()
}

fn final_state(r: &Run) -> State {
    r.log.last().unwrap().x
}

/// The SQP's plans from both QP paths at 200 recorded-like states along the
/// Case I reference: the first thrust to 1e-6 of its bound after convergence.
/// Both solve the same QPs to 1e-9 and the SQP stops at a 1e-6 cost change, so
/// the plans agree to the SQP's own tolerance; a different QP (a dropped
/// constraint, another softening) would move them by 1e-2 and more.
#[test]
fn same_sqp_solutions_at_fixed_states() {
    let plan = case_one_plan();
    let uuv = Uuv::default();
    let make = |solver| {
        let s = NmpcSettings {
            qp_solver: solver,
            max_iter: 100,
            ..Default::default()
        };
        Nmpc::new(s, uuv.clone()).unwrap()
    };
    let (mut a, mut b) = (make(QpSolverKind::Riccati), make(QpSolverKind::Clarabel));
    let mut worst_u = 0.0_f64;
    let mut worst_cost = 0.0_f64;
    for i in 0..200 {
        let t = 0.1 * i as f64;
        let mut x = plan.reference(t);
        for (j, v) in x.iter_mut().enumerate() {
            *v += 0.01 * ((i * 8 + j) as f64 * 0.7).sin();
        }
        for nm in [&mut a, &mut b] {
            nm.sample_references(t, |s| plan.reference(s));
            nm.reset();
        }
        let ia = a.solve(&x, &Thrust::zeros(), 0).unwrap();
        let ib = b.solve(&x, &Thrust::zeros(), 0).unwrap();
        assert!(ia.converged && ib.converged, "t = {t}: {ia:?} {ib:?}");
        let du = (a.planned_thrust()[0] - b.planned_thrust()[0]).amax() / 500.0;
        worst_u = worst_u.max(du);
        worst_cost = worst_cost.max((ia.cost - ib.cost).abs() / ib.cost.max(1.0));
    }
    eprintln!("worst first-thrust difference {worst_u:.2e} of u_max, cost {worst_cost:.2e}");
    assert!(worst_cost < 1e-6, "cost {worst_cost:.2e}");
    assert!(worst_u < 1e-3, "thrust {worst_u:.2e}");
    assert_eq!(a.qp_fallbacks(), 0);
}

/// Case I closed loop on both paths. Exact-feedback MPC: the final state and the
/// MSE to 1e-6 (what both paths' solutions agree to, fed back for 2000 ticks).
/// Quantized feedback: the trigger and the quantizer make bitwise-discrete
/// decisions (fire or not; which 1 cm cell), so solutions that agree to 1e-9
/// can flip one decision and the runs then differ by a quantizer step; what is
/// compared there is the docking outcome and the MSE to 25 % (measured: 4-10 %,
/// depending on where the first decision flips; a broken path misses by orders).
#[test]
fn case_one_on_both_paths() {
    let c = run(ControllerKind::Mpc, true, QpSolverKind::Clarabel);
    // The Riccati path with and without the active-set Newton.
    for active_set in [false, true] {
        let r = run_with(ControllerKind::Mpc, true, QpSolverKind::Riccati, active_set);
        let dx = (final_state(&r) - final_state(&c)).amax();
        let dmse = (r.metrics.mse_position_mean - c.metrics.mse_position_mean).abs();
        eprintln!("exact MPC (active set {active_set}): final state {dx:.2e}, MSE {dmse:.2e}");
        assert!(dx < 1e-6, "final state differs by {dx:.2e}");
        assert!(
            dmse < 1e-6 * c.metrics.mse_position_mean.max(1e-6),
            "{dmse:.2e}"
        );
        assert_eq!(r.metrics.solver_failures, 0);
    }

    for kind in [ControllerKind::Etqmpc, ControllerKind::Mpc] {
        let r = run(kind, false, QpSolverKind::Riccati);
        let c = run(kind, false, QpSolverKind::Clarabel);
        let (mr, mc) = (&r.metrics, &c.metrics);
        eprintln!(
            "{kind:?}: final pos error {:.2e} vs {:.2e}, MSE {:.4e} vs {:.4e}, solves {} vs {}, \
             final state diff {:.2e}",
            mr.final_position_error,
            mc.final_position_error,
            mr.mse_position_mean,
            mc.mse_position_mean,
            mr.solves,
            mc.solves,
            (final_state(&r) - final_state(&c)).amax()
        );
        assert_eq!(mr.solver_failures, 0);
        assert!(mr.final_position_error < 0.03);
        let rel = (mr.mse_position_mean - mc.mse_position_mean).abs() / mc.mse_position_mean;
        assert!(
            rel < 0.25,
            "{kind:?}: MSE {} vs {}",
            mr.mse_position_mean,
            mc.mse_position_mean
        );
    }
}

/// `qp_first_active_set_min_horizon`: the first QP of each solve tried by the active-set
/// Newton (from the thrusts the warm start holds at a bound) gives the SQP the
/// same solutions as the interior point, and answers nearly every first QP at
/// a long horizon. A nominal closed loop at N = 20 through Case I's saturated
/// acceleration (t = 5-9 s), driven by the solver with it off; the other solves
/// the same states, warm-started from its own plans.
#[test]
fn first_qp_newton_gives_the_interior_points_solutions() {
    let plan = case_one_plan();
    let uuv = Uuv::default();
    let make = |first| {
        let s = NmpcSettings {
            horizon: 20,
            max_iter: 100,
            qp_first_active_set_min_horizon: min_horizon_everywhere(first),
            ..Default::default()
        };
        Nmpc::new(s, uuv.clone()).unwrap()
    };
    let (mut base, mut first) = (make(false), make(true));
    let mut x = plan.reference(5.0);
    x[0] -= 0.05;
    let mut u = Thrust::zeros();
    let (mut worst_u, mut worst_cost) = (0.0_f64, 0.0_f64);
    let (mut all_newton, mut saturated) = (0, 0);
    let ticks = 400;
    for tick in 0..ticks {
        let t = 5.0 + 0.01 * tick as f64;
        for nm in [&mut base, &mut first] {
            nm.sample_references(t, |s| plan.reference(s));
        }
        let shift = usize::from(tick > 0);
        let ib = base.solve(&x, &u, shift).unwrap();
        let i_f = first.solve(&x, &u, shift).unwrap();
        assert!(ib.converged && i_f.converged, "t = {t}: {ib:?} {i_f:?}");
        // Every QP of the solve by the Newton: the first one included (the
        // other never answers a first QP by it).
        // (The crossover's and the polish's answers are not the guess's: left out.)
        let by_guess = |i: &controller::nmpc::SolveInfo| {
            (i.qp_active_set - i.qp_crossover - i.qp_polished) as usize
        };
        all_newton += usize::from(by_guess(&i_f) == i_f.iterations);
        assert!(by_guess(&ib) < ib.iterations);
        let held = base
            .planned_thrust()
            .iter()
            .flatten()
            .filter(|v| v.abs() >= 500.0 * (1.0 - 1e-9));
        saturated += usize::from(held.count() > 0);
        let du = (base.planned_thrust()[0] - first.planned_thrust()[0]).amax() / 500.0;
        worst_u = worst_u.max(du);
        worst_cost = worst_cost.max((ib.cost - i_f.cost).abs() / ib.cost.max(1.0));
        u = base.planned_thrust()[0];
        x = uuv.rk4(&x, &u, &controller::Wrench::zeros(), 0.01);
    }
    eprintln!(
        "first QP by the Newton in {all_newton} of {ticks} solves ({saturated} with a thrust \
         at its bound); worst first-thrust difference {worst_u:.2e} of u_max, cost {worst_cost:.2e}"
    );
    // Both solve the same QPs, to 1e-9 or (the Newton) exactly, from the same
    // warm starts, and stop at the same points (measured: first thrust 2e-8 of
    // u_max apart, cost 1e-13); a QP answered wrongly by the Newton moves the
    // plan by far more than 1e-6.
    assert!(worst_cost < 1e-9, "cost {worst_cost:.2e}");
    assert!(worst_u < 1e-6, "thrust {worst_u:.2e}");
    // The guess is exercised: thrust saturates in much of this stretch, and
    // the Newton's answers are the rule (measured 394 of 400; with the
    // bounds' signs swapped in the guess, 261, the corrections mending some).
    assert!(saturated >= ticks / 4, "{saturated} solves saturated");
    assert!(all_newton >= ticks * 9 / 10, "{all_newton} of {ticks}");
    assert_eq!(first.qp_fallbacks(), 0);
}

/// A solve depends on nothing but its inputs and the plan buffers (what an FMU
/// state snapshot keeps) with the first-QP Newton on too: at every tick of a
/// nominal closed loop through Case I's saturated acceleration, a fresh NMPC
/// given the running one's plan solves bit for bit as it does. With the later
/// QPs' Newton off, their interior point warm-starts from the last QP's, which
/// must then be this solve's, not a point left from an earlier one.
#[test]
fn first_qp_newton_keeps_each_solve_independent_of_the_earlier_ones() {
    let plan = case_one_plan();
    let uuv = Uuv::default();
    for qp_active_set in [false, true] {
        let settings = NmpcSettings {
            horizon: 20,
            max_iter: 100,
            qp_active_set,
            qp_first_active_set_min_horizon: MIN_HORIZON_ALWAYS,
            ..Default::default()
        };
        let mut running = Nmpc::new(settings.clone(), uuv.clone()).unwrap();
        let mut x = plan.reference(5.0);
        x[0] -= 0.05;
        let mut u = Thrust::zeros();
        for tick in 0..150 {
            let t = 5.0 + 0.01 * tick as f64;
            let mut fresh = Nmpc::new(settings.clone(), uuv.clone()).unwrap();
            fresh.import_plan(&running.export_plan()).unwrap();
            for nm in [&mut running, &mut fresh] {
                nm.sample_references(t, |s| plan.reference(s));
            }
            let shift = usize::from(tick > 0);
            let a = running.solve(&x, &u, shift).unwrap();
            let b = fresh.solve(&x, &u, shift).unwrap();
            assert_eq!(a, b, "qp_active_set {qp_active_set}, tick {tick}");
            assert_eq!(running.planned_thrust(), fresh.planned_thrust());
            u = running.planned_thrust()[0];
            x = uuv.rk4(&x, &u, &controller::Wrench::zeros(), 0.01);
        }
    }
}
