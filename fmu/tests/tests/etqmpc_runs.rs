//! The packed controller FMU's runs against the in-process scenario runner
//! (run `make fmu` first; `make test` does): stepped Gauss-Seidel with the
//! packed `uuv_plant.fmu`, with the lossy link, with each solver parameter
//! flipped, over steps of several ticks, and with its measurement guard.

use controller::docking::{ControllerKind, DockingController};
use controller::nmpc::NmpcSettings;
use controller::scenario::{Run, Scenario};
use controller::{State, Thrust};
use fmi2::types::*;
use fmu_tests::cosim::{HOV, PLANT_IN, PLANT_INIT, PLANT_STATE, THRUST, UUV};
use fmu_tests::{Fmu, Instance};

mod common;
mod controller_loop;
use common::{controller_of, hov_at, try_controller};
use controller_loop::*;

/// Controller FMU + plant FMU, Gauss-Seidel at h = 0.01 s, against the in-process run.
fn gauss_seidel_matches_in_process(case: u8) {
    let s = Scenario::case(case).unwrap();
    let reference = s.run(ControllerKind::Etqmpc, false).unwrap();
    let c = controller(&format!("gs-c{case}"), &s);
    let p = Instance::new(Fmu::plant(), &format!("gs-p{case}"));
    p.setup(0.0);
    p.enter_init();
    assert_eq!(p.set(&PLANT_INIT, &s.uuv0), Status::Ok);
    assert_eq!(p.exit_init(), Status::Ok);
    let [fx, fy, fz] = s.current_force;
    let dist = [fx, fy, fz, s.current_moment];
    let (mut dx, mut du) = (0.0_f64, 0.0_f64);
    let dt = s.dt();
    for (k, rec) in reference.log.iter().enumerate() {
        let t = k as f64 * dt;
        let (_, x) = p.get(&PLANT_STATE);
        c.set(&UUV, &x);
        c.set(&HOV, &hov_at(&s, t));
        assert_eq!(c.step(t, dt), Status::Ok);
        let (_, u) = c.get(&THRUST);
        dx = (0..8).fold(dx, |m, i| m.max((x[i] - rec.x[i]).abs()));
        du = (0..6).fold(du, |m, i| m.max((u[i] - rec.thrust[i]).abs()));
        let mut inp = u.clone();
        inp.extend_from_slice(&dist);
        p.set(&PLANT_IN, &inp);
        assert_eq!(p.step(t, dt), Status::Ok);
    }
    eprintln!(
        "case {case}: largest difference: state {dx:e}, thrust {du:e}; {} solves",
        reference.metrics.solves
    );
    assert!(
        dx <= 1e-12 && du <= 1e-12,
        "case {case}: state {dx:e}, thrust {du:e}"
    );
    let (_, n) = c.get_int(&["solves", "solverFailures"]);
    assert_eq!(n[0] as u64, reference.metrics.solves, "case {case}");
    assert_eq!(n[1] as u64, reference.metrics.solver_failures);
    assert!(reference.metrics.final_position_error < 0.03);
}

/// Case II behind a lossy, late, bandwidth-limited link.
fn lossy_link(s: &mut Scenario) {
    s.link.loss = controller::link::LossModel::bursty(0.1, 20.0);
    s.link.latency = 0.2;
    s.link.bandwidth = 5400.0;
    s.link.seed = 7;
}

fn set_lossy_link(c: &Instance) {
    assert_eq!(
        c.set(
            &[
                "link.loss",
                "link.burstLength",
                "link.latency",
                "link.bandwidth"
            ],
            &[0.1, 20.0, 0.2, 5400.0]
        ),
        Status::Ok
    );
    assert_eq!(c.set_int(&["link.seed"], &[7]), Status::Ok);
}

/// Run the controller `c` against the in-process plant of `case` for as many
/// ticks as `reference` logged: the largest thrust difference from its log.
fn largest_thrust_difference(c: &Instance, case: u8, reference: &Run) -> f64 {
    let mut lp = Loop::new(case);
    let mut du = 0.0_f64;
    for rec in &reference.log {
        lp.step(c);
        let u = thrust_of(c);
        du = (0..6).fold(du, |m, i| m.max((u[i] - rec.thrust[i]).abs()));
    }
    du
}

#[test]
fn the_link_in_the_fmu_equals_the_scenario_runners() {
    // The FMU's link parameters give the same closed loop as Scenario::run_linked
    // (the same LinkedSensor), bit for bit (1e-12 would catch a tick's offset in
    // the roll-forward or a different loss draw, which change the thrust by newtons).
    let mut s = Scenario::case(2).unwrap();
    lossy_link(&mut s);
    let reference = s.run_linked(ControllerKind::Etqmpc, false).unwrap();
    let (c, st) = try_controller("link", &s, &s.uuv0, set_lossy_link);
    assert_eq!(st, Status::Ok, "{:?}", c.take_log());
    let du = largest_thrust_difference(&c, 2, &reference);
    assert!(du <= 1e-12, "thrust differs by {du:e}");
    let stats = reference.link.unwrap();
    let (_, n) = c.get_int(&[
        "link.messagesLost",
        "link.bitsSent",
        "transmissions",
        "solves",
    ]);
    assert!(stats.messages_lost > 0);
    assert_eq!(
        (n[0] as u64, n[1] as u64, n[2] as u64, n[3] as u64),
        (
            stats.messages_lost,
            stats.bits_sent,
            stats.channel_updates,
            reference.metrics.solves
        )
    );
}

/// An NMPC parameter reaches the NMPC: set by `configure` (to the other of its
/// default), the FMU's Case I closed loop equals Scenario::run with the setting
/// `set` makes, bit for bit, and differs from the default's (the quantized run
/// parts from it at a trigger decision).
fn parameter_equals_the_scenario_runners(
    name: &str,
    configure: impl Fn(&Instance),
    set: impl Fn(&mut NmpcSettings),
) {
    let mut s = Scenario::case(1).unwrap();
    let default = s.run(ControllerKind::Etqmpc, false).unwrap();
    set(&mut s.controller.nmpc);
    let reference = s.run(ControllerKind::Etqmpc, false).unwrap();
    let (c, st) = try_controller(name, &s, &s.uuv0, configure);
    assert_eq!(st, Status::Ok, "{:?}", c.take_log());
    // Bit for bit (measured 0 for all five): with any tolerance, an FMU that
    // ignored a setting moving the thrust by less would pass the check below too.
    let du = largest_thrust_difference(&c, 1, &reference);
    assert!(du == 0.0, "{name}: thrust differs by {du:e}");
    let (_, n) = c.get_int(&["solves"]);
    assert_eq!(n[0] as u64, reference.metrics.solves);
    // The setting moves the run (else the comparison shows nothing): its thrust,
    // not its solve count, which can coincide (first-QP Newton at every N: 740
    // solves either way since the plan's age counts the local law's ticks).
    let moved = default
        .log
        .iter()
        .zip(&reference.log)
        .any(|(a, b)| a.thrust != b.thrust);
    assert!(moved, "{name}: the setting does not change the run");
}

/// A Boolean NMPC parameter set to the other of Case I's value of `field`
/// against the scenario runner with that setting
/// ([`parameter_equals_the_scenario_runners`]).
fn boolean_parameter_flipped(name: &str, field: fn(&mut NmpcSettings) -> &mut bool) {
    let flipped = !*field(&mut Scenario::case(1).unwrap().controller.nmpc);
    parameter_equals_the_scenario_runners(
        name,
        |c| assert_eq!(c.set_bool(&[name], &[flipped]), Status::Ok),
        |n| *field(n) = flipped,
    );
}

#[test]
fn the_active_set_parameter_equals_the_scenario_runners() {
    // On by default: switched off.
    boolean_parameter_flipped("nmpc.qpActiveSet", |n| &mut n.qp_active_set);
}

#[test]
fn the_rti_parameter_equals_the_scenario_runners() {
    // Off by default (the SQP iterates to the KKT tolerance): switched on.
    boolean_parameter_flipped("nmpc.rti", |n| &mut n.rti);
}

#[test]
fn rti_beyond_its_measured_horizons_is_warned_at_exit_init() {
    // ETQMPC with `nmpc.rti` above N = 20 tracks far worse (docs/performance.md):
    // exitInit says so with fmi2Warning and runs; at N = 20, and for periodic MPC
    // (controller 1) at N = 50, it is fmi2OK.
    let s = Scenario::case(1).unwrap();
    for (controller, n, warned) in [(0, 50, true), (0, 20, false), (1, 50, false)] {
        let (c, st) = try_controller("rti-n", &s, &s.uuv0, |c| {
            assert_eq!(c.set_bool(&["nmpc.rti"], &[true]), Status::Ok);
            assert_eq!(
                c.set_int(&["N", "controller"], &[n, controller]),
                Status::Ok
            );
        });
        let log = c.take_log();
        let said = log
            .iter()
            .any(|l| l.message.contains("parameter `nmpc.rti`"));
        assert_eq!(
            st,
            if warned { Status::Warning } else { Status::Ok },
            "{log:?}"
        );
        assert_eq!(said, warned, "{log:?}");
        assert_eq!(c.step(0.0, s.dt()), Status::Ok);
    }
}

#[test]
fn the_first_qp_active_set_parameter_equals_the_scenario_runners() {
    // From N = 8 by default.
    min_horizon_parameter_at_always(
        "nmpc.qpFirstActiveSetMinHorizon",
        |n| &mut n.qp_first_active_set_min_horizon,
        NmpcSettings::first_qp_active_set,
    );
}

#[test]
fn the_law_warm_start_parameter_equals_the_scenario_runners() {
    // From N = 10 by default.
    min_horizon_parameter_at_always(
        "nmpc.lawWarmStartMinHorizon",
        |n| &mut n.law_warm_start_min_horizon,
        NmpcSettings::law_warm_start,
    );
}

#[test]
fn the_adjoint_iterations_parameter_equals_the_scenario_runners() {
    // From N = 10 by default.
    min_horizon_parameter_at_always(
        "nmpc.adjointIterationsMinHorizon",
        |n| &mut n.adjoint_iterations_min_horizon,
        NmpcSettings::adjoint_iterations,
    );
}

/// A `*MinHorizon` parameter at `MIN_HORIZON_ALWAYS` (its feature on at every
/// N) against the scenario runner with the setting `field` alike
/// ([`parameter_equals_the_scenario_runners`]). The feature (`on`) is off at
/// Case I's N = 5 by default, so the comparison is one with it switched on.
fn min_horizon_parameter_at_always(
    name: &str,
    field: fn(&mut NmpcSettings) -> &mut usize,
    on: fn(&NmpcSettings) -> bool,
) {
    let nmpc = Scenario::case(1).unwrap().controller.nmpc;
    assert_eq!(nmpc.horizon, 5);
    assert!(!on(&nmpc), "{name}: on at Case I's N = 5 by default");
    let always = controller::nmpc::MIN_HORIZON_ALWAYS;
    parameter_equals_the_scenario_runners(
        name,
        |c| assert_eq!(c.set_int(&[name], &[always as i32]), Status::Ok),
        |n| *field(n) = always,
    );
}

#[test]
fn fmu_state_with_a_link_reproduces_bit_for_bit() {
    // The link's queue, loss-chain state and thrust ring are part of the FMU state.
    let mut s = Scenario::case(2).unwrap();
    lossy_link(&mut s);
    let (c, st) = try_controller("link-state", &s, &s.uuv0, set_lossy_link);
    assert_eq!(st, Status::Ok);
    let mut lp = Loop::new(2);
    lp.run(&c, 150);
    let (x, k) = (lp.x, lp.k);
    let fs = c.get_state();
    let first = lp.run(&c, 150);
    let blob = c.serialize(fs);
    let fresh = Instance::new(Fmu::controller(), "link-state-fresh");
    fresh.restore(&blob);
    c.free_state(fs);
    let mut lp2 = Loop::new(2);
    lp2.x = x;
    lp2.k = k;
    assert_eq!(lp2.run(&fresh, 150), first);
}

#[test]
fn gauss_seidel_with_the_plant_fmu_equals_in_process_case_1() {
    gauss_seidel_matches_in_process(1);
}

#[test]
fn gauss_seidel_with_the_plant_fmu_equals_in_process_case_2() {
    gauss_seidel_matches_in_process(2);
}

/// Case I in closed loop with the plant FMU at communication step `ticks * Ts`
/// for `steps` steps: each step's thrust equals, bit for bit, the mean of the
/// in-process controller's over the step's ticks on the held sample (the first
/// a `step`, the rest `step_held`). Returns the controller instance, the plant
/// instance and the in-process controller.
fn held_steps_equal_the_in_process_controller(
    ticks: usize,
    steps: usize,
) -> (Instance, Instance, DockingController) {
    let s = Scenario::case(1).unwrap();
    let dt = s.dt();
    let h = ticks as f64 * dt;
    let c = controller("held", &s);
    let p = Instance::new(Fmu::plant(), "held-p");
    p.setup(0.0);
    p.enter_init();
    p.set(&PLANT_INIT, &s.uuv0);
    assert_eq!(p.exit_init(), Status::Ok);
    let x0 = State::from(s.uuv0);
    let mut inproc =
        DockingController::new(ControllerKind::Etqmpc, &s.controller, &x0, &s.dock).unwrap();
    let umax = s.controller.thrusters.u_max;
    for k in 0..steps {
        let t = k as f64 * h;
        let x = p.get(&PLANT_STATE).1;
        c.set(&UUV, &x);
        c.set(&HOV, &hov_at(&s, t));
        assert_eq!(c.step(t, h), Status::Ok, "{:?}", c.take_log());
        let (_, u) = c.get(&THRUST);
        let xs = State::from_column_slice(&x);
        let dock = s.dock_state(t);
        let mut sum = Thrust::zeros();
        for j in 0..ticks {
            let tj = (ticks * k + j) as f64 * dt;
            let out = if j == 0 {
                inproc.step(tj, &xs, &dock)
            } else {
                inproc.step_held(tj, &xs, &dock)
            };
            sum += out.thrust;
        }
        let mean = (sum / ticks as f64).map(|v| v.clamp(-umax, umax));
        assert_eq!(u, mean.as_slice(), "step {k}");
        assert!(u.iter().all(|v| v.abs() <= umax));
        let mut inp = u.clone();
        inp.extend_from_slice(&[0.0; 4]);
        p.set(&PLANT_IN, &inp);
        assert_eq!(p.step(t, h), Status::Ok);
    }
    let (_, n) = c.get_int(&["solves"]);
    assert_eq!(n[0] as u64, inproc.stats().solves);
    (c, p, inproc)
}

#[test]
fn a_step_of_five_ticks_runs_them_with_inputs_held() {
    let (c, p, _) = held_steps_equal_the_in_process_controller(5, 400);
    let s = Scenario::case(1).unwrap();
    let (_, n) = c.get_int(&["solves"]);
    let x = p.get(&PLANT_STATE).1;
    let dock = s.dock.pose_at(20.0);
    let err =
        ((x[0] - dock[0]).powi(2) + (x[1] - dock[1]).powi(2) + (x[2] - dock[2]).powi(2)).sqrt();
    eprintln!(
        "h = 0.05 s: final docking error {err:.4} m, {} solves",
        n[0]
    );
    // Inputs held over 50 ms cost accuracy (13-22 cm here depending on the QP
    // path, against < 3 cm at h = Ts) and solves (the held sample drifts from the
    // prediction); a controller that ignored the later ticks ends metres away.
    assert!(err < 0.3, "final docking error {err} m");
}

#[test]
fn a_step_longer_than_the_frozen_check_is_one_held_sample() {
    // `frozen_after` + 10 ticks per step (30 at the default 20): the inputs held over a step
    // are one sample, not a frozen sensor (before, ticks 21-30 of every step were
    // taken as frozen and dead-reckoned, and nothing was reported).
    let frozen_after = Scenario::case(1)
        .unwrap()
        .controller
        .measurement
        .frozen_after;
    let (c, _, inproc) = held_steps_equal_the_in_process_controller(frozen_after + 10, 20);
    let (_, g) = c.get_int(&["guard.frozenSamples", "guard.gatedSamples"]);
    assert_eq!(g, [0, 0]);
    assert_eq!(inproc.stats().measurement.frozen, 0);
}

/// A controller at h = Ts whose `uuv.*` input is `x(k)` at step k; each step's
/// status and the guard's counters after the run.
fn guarded_run(
    guard: bool,
    x: impl Fn(usize) -> [f64; 8],
    steps: usize,
) -> (Vec<Status>, [i32; 2]) {
    let s = Scenario::case(1).unwrap();
    let c = controller_of("guard", &s, |c| {
        assert_eq!(c.set_bool(&["guard.enabled"], &[guard]), Status::Ok);
    });
    let dt = s.dt();
    let statuses = (0..steps)
        .map(|k| {
            let t = k as f64 * dt;
            c.set(&UUV, &x(k));
            c.set(&HOV, &hov_at(&s, t));
            let st = c.step(t, dt);
            let (_, u) = c.get(&THRUST);
            let umax = s.controller.thrusters.u_max;
            assert!(u.iter().all(|v| v.is_finite() && v.abs() <= umax));
            st
        })
        .collect();
    let (_, g) = c.get_int(&["guard.frozenSamples", "guard.gatedSamples"]);
    let warned = c
        .take_log()
        .iter()
        .filter(|l| l.message.contains("measurement guard"))
        .count();
    assert_eq!(
        warned > 0,
        g != [0, 0],
        "a guard event is logged, and only then"
    );
    (statuses, [g[0], g[1]])
}

#[test]
fn the_guard_reports_a_frozen_sensor_and_a_jump_and_can_be_switched_off() {
    // 25 bit-identical samples: the 21st on is frozen (20 repeats), 5 of them,
    // each step answered with fmi2Warning.
    let still = |_| [0.0; 8];
    let (st, g) = guarded_run(true, still, 25);
    assert_eq!(g, [5, 0]);
    assert!(st[..20].iter().all(|s| *s == Status::Ok), "{st:?}");
    assert!(st[20..].iter().all(|s| *s == Status::Warning), "{st:?}");
    // A 5 m jump of uuv.x at step 10 in a slowly moving state (no repeats):
    // gated until the re-acquire rule takes it after 20 consistent samples.
    let jump = |k: usize| {
        let mut x = [0.0; 8];
        x[0] = 1e-4 * k as f64 + if k >= 10 { 5.0 } else { 0.0 };
        x
    };
    let (st, g) = guarded_run(true, jump, 40);
    assert_eq!(g, [0, 19]);
    assert_eq!(st[10], Status::Warning);
    // Off: every finite sample is used; nothing counted or logged.
    for x in [&still as &dyn Fn(usize) -> [f64; 8], &jump] {
        let (st, g) = guarded_run(false, x, 40);
        assert_eq!(g, [0, 0]);
        assert!(st.iter().all(|s| *s == Status::Ok), "{st:?}");
    }
}
