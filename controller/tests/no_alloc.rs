//! The hot path allocates nothing (issue #6): a counting global allocator
//! around full `Nmpc::solve` calls on the Riccati path after a warm-up solve,
//! with and without the active-set Newton, and around every tick of the
//! controller in the Case I closed loop.

mod common;

use common::{case_one_plan, off_reference};
use controller::docking::{ControllerKind, DockingController};
use controller::nmpc::{
    min_horizon_everywhere, Nmpc, NmpcSettings, QpSolverKind, SolveInfo, MIN_HORIZON_ALWAYS,
};
use controller::scenario::Scenario;
use controller::{State, Thrust, Uuv};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Bytes allocated on this thread (the test harness runs others beside it).
    static BYTES: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = BYTES.try_with(|b| b.set(b.get() + layout.size()));
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = BYTES.try_with(|b| b.set(b.get() + new_size));
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocated() -> usize {
    BYTES.with(|b| b.get())
}

/// One solve at `tick`, asserting that it hands nothing to Clarabel (which
/// allocates) and, after the first tick (which may touch lazily initialised
/// state), allocates nothing; `what` names the case.
fn solve_allocating_nothing(
    nmpc: &mut Nmpc,
    x: &State,
    u: &Thrust,
    shift: usize,
    tick: usize,
    what: &str,
) -> SolveInfo {
    let before = allocated();
    let info = nmpc.solve(x, u, shift).unwrap();
    let bytes = allocated() - before;
    assert_eq!(
        info.qp_fallbacks, 0,
        "{what} tick {tick}: a fallback (Clarabel allocates)"
    );
    if tick > 0 {
        assert_eq!(bytes, 0, "{what} tick {tick}: {bytes} bytes");
    }
    info
}

/// A nominal closed loop of `ticks` solves at 0.01 s along Case I's plan from
/// `off_reference` at 2 s, each by [`solve_allocating_nothing`]; `each` sees
/// every solve's info and the state it leads to.
fn nominal_loop(
    nmpc: &mut Nmpc,
    ticks: usize,
    what: &str,
    mut each: impl FnMut(&SolveInfo, &State),
) {
    let (plan, uuv) = (case_one_plan(), Uuv::default());
    let mut x = off_reference(&plan, 2.0);
    let mut u = Thrust::zeros();
    for tick in 0..ticks {
        let t = 2.0 + 0.01 * tick as f64;
        nmpc.sample_references(t, |s| plan.reference(s));
        let shift = usize::from(tick > 0);
        let info = solve_allocating_nothing(nmpc, &x, &u, shift, tick, what);
        u = nmpc.planned_thrust()[0];
        x = uuv.rk4(&x, &u, &Default::default(), 0.01);
        each(&info, &x);
    }
}

#[test]
fn riccati_sqp_solve_allocates_nothing() {
    let plan = case_one_plan();
    // (horizon, RTI, qp_active_set, qp_first_active_set)
    let cases = [
        (5, false, false, false),
        (20, false, false, false),
        (100, false, false, false),
        (20, true, false, false),
        (5, false, true, false),
        (20, false, true, false),
        (100, false, true, false),
        (5, false, true, true),
        (100, false, true, true),
        (20, true, false, true),
    ];
    for (horizon, rti, qp_active_set, qp_first_active_set) in cases {
        let settings = NmpcSettings {
            horizon,
            rti,
            qp_solver: QpSolverKind::Riccati,
            qp_active_set,
            qp_first_active_set_min_horizon: min_horizon_everywhere(qp_first_active_set),
            ..Default::default()
        };
        let mut by_active_set = 0;
        let mut nmpc = Nmpc::new(settings, Uuv::default()).unwrap();
        let mut u = Thrust::zeros();
        for tick in 0..30 {
            let t = 5.0 + 0.01 * tick as f64;
            let x = off_reference(&plan, t);
            nmpc.sample_references(t, |s| plan.reference(s));
            let what = format!("N = {horizon} rti {rti}");
            let info = solve_allocating_nothing(&mut nmpc, &x, &u, 1, tick, &what);
            by_active_set += info.qp_active_set;
            u = nmpc.planned_thrust()[0];
        }
        // The active-set path is the one measured where it is on.
        assert_eq!(
            by_active_set > 0,
            qp_active_set || qp_first_active_set,
            "N = {horizon}: {by_active_set}"
        );
    }
}

/// The adjoint iterations (`nmpc.adjoint_iterations_min_horizon`, on from N = 10) allocate
/// nothing either: a closed loop at N = 100 on the nominal model from an
/// offset, where every solve's third iteration keeps the Jacobians.
#[test]
fn adjoint_iterations_allocate_nothing() {
    let settings = NmpcSettings {
        horizon: 100,
        ..Default::default()
    };
    let mut nmpc = Nmpc::new(settings, Uuv::default()).unwrap();
    let mut adjoint = 0;
    nominal_loop(&mut nmpc, 30, "adjoint", |info, _| {
        adjoint += info.adjoint_iterations
    });
    // Measured: one per solve.
    assert!(adjoint >= 25, "{adjoint} adjoint iterations");
}

/// The whole controller tick allocates nothing: the Case I closed loop on
/// quantized feedback (the paper's), ETQMPC and periodic MPC, every tick of the
/// 20 s after the first solve, with the per-solve history off (as in the FMU).
/// These runs reach every path of the active-set Newton, the terminal cone on
/// its boundary included (429 boundary steps in the ETQMPC run, 1231 in MPC's,
/// counted once with a temporary print), and the interior point's.
#[test]
fn closed_loop_ticks_allocate_nothing() {
    let case_1 = Scenario::case(1).unwrap();
    let plant = case_1.controller.uuv().unwrap();
    // ETQMPC twice: as it is (N = 5: its solves after the plan ran out start
    // from the held last thrust), and with the local law's warm start on at
    // every horizon (`nmpc.law_warm_start_min_horizon`), which compares the
    // law's rollout with the held thrust and starts from the cheaper.
    for (kind, law_always) in [
        (ControllerKind::Etqmpc, false),
        (ControllerKind::Etqmpc, true),
        (ControllerKind::Mpc, false),
    ] {
        let mut scenario = case_1.clone();
        if law_always {
            scenario.controller.nmpc.law_warm_start_min_horizon = MIN_HORIZON_ALWAYS;
        }
        let x0 = State::from(scenario.uuv0);
        let mut ctrl =
            DockingController::new(kind, &scenario.controller, &x0, &scenario.dock).unwrap();
        ctrl.set_history(false);
        let mut x = x0;
        let mut after_first = false;
        for k in 0..scenario.steps() {
            let t = k as f64 * scenario.dt();
            let dock = scenario.dock_state(t);
            let before = allocated();
            let out = ctrl.step(t, &x, &dock);
            let bytes = allocated() - before;
            if after_first {
                assert_eq!(bytes, 0, "{kind:?} tick {k}: {bytes} bytes");
            }
            after_first |= out.triggered();
            x = plant.rk4(&x, &out.thrust, &scenario.disturbance(&x), scenario.dt());
        }
        assert!(
            ctrl.stats().solves > 500,
            "{kind:?}: {}",
            ctrl.stats().solves
        );
        // The law's path is reached where it is on (measured: the law's
        // rollout taken in 98 of 744 solves); periodic MPC solves every tick,
        // so its plan never runs out.
        let law = ctrl.stats().law_warm_starts;
        if law_always {
            assert!(law >= 50, "{law} warm starts from the law");
        } else {
            assert_eq!(law, 0, "{kind:?}");
        }
    }
}

/// With the velocity box binding (its surge bound, 0.1 m/s, below the plan's
/// speed, 0.15-0.29 m/s over these ticks), the active-set Newton holds the surge
/// rows on their bound and polishes the interior point's answers: that
/// allocates nothing either.
#[test]
fn velocity_rows_in_the_newton_allocate_nothing() {
    let defaults = NmpcSettings::default();
    let mut velocity_bounds = defaults.velocity_bounds;
    velocity_bounds[0] = 0.1;
    let settings = NmpcSettings {
        velocity_bounds,
        ..defaults
    };
    let mut nmpc = Nmpc::new(settings, Uuv::default()).unwrap();
    let (mut polished, mut newton, mut held) = (0, 0, 0);
    nominal_loop(&mut nmpc, 60, "velocity rows", |info, x| {
        polished += info.qp_polished;
        newton += info.qp_active_set;
        // On the bound with a zero slack: the rows held as equalities.
        held += usize::from((x[4] - 0.1).abs() < 1e-6 && info.box_slack == 0.0);
    });
    // The path is the one measured (measured: 50 polished, 181 QPs by the
    // Newton, the surge on its bound after 49 of the ticks; with the
    // velocity rows refused by the Newton's guess, none polished).
    assert!(
        polished >= 30 && newton >= 100,
        "{polished} polished, {newton} by the Newton"
    );
    assert!(held >= 40, "{held} ticks on the bound");
}
