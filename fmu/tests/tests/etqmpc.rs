//! Importer-side tests of the packed `target/fmu/etqmpc.fmu` (the controller),
//! alone, against the in-process controller, and stepped Gauss-Seidel with the
//! packed `uuv_plant.fmu` (run `make fmu` first; `make test` does).

use controller::docking::{ControllerKind, DockingController};
use controller::scenario::{Run, Scenario};
use controller::{State, Thrust, Uuv};
use fmi2::types::*;
use fmu_tests::cosim::{HOV, PLANT_IN, PLANT_INIT, PLANT_STATE, THRUST, UUV};
use fmu_tests::{Fmu, Instance};
use std::f64::consts::PI;

mod common;
use common::{controller_of, hov_at, try_controller};

const REALS_OUT: [&str; 18] = [
    "thrust[1]",
    "thrust[2]",
    "thrust[3]",
    "thrust[4]",
    "thrust[5]",
    "thrust[6]",
    "tau.X",
    "tau.Y",
    "tau.Z",
    "tau.N",
    "ref.x",
    "ref.y",
    "ref.z",
    "ref.psi",
    "ref.u",
    "ref.v",
    "ref.w",
    "ref.r",
];
const COUNTERS: [&str; 6] = [
    "solves",
    "transmissions",
    "solverFailures",
    "rejectedSamples",
    "guard.frozenSamples",
    "guard.gatedSamples",
];

fn controller(name: &str, s: &Scenario) -> Instance {
    controller_of(name, s, |_| {})
}

/// Every output, as bits (Reals, then counters, then `triggered`).
fn outputs(c: &Instance) -> Vec<u64> {
    let (s1, r) = c.get(&REALS_OUT);
    let (s2, i) = c.get_int(&COUNTERS);
    let (s3, b) = c.get_bool(&["triggered", "localMode"]);
    assert_eq!((s1, s2, s3), (Status::Ok, Status::Ok, Status::Ok));
    r.iter()
        .map(|v| v.to_bits())
        .chain(i.iter().map(|&v| v as u64))
        .chain(b.iter().map(|&v| v as u64))
        .collect()
}

fn thrust_of(c: &Instance) -> Thrust {
    Thrust::from_column_slice(&c.get(&THRUST).1)
}

/// The scenario's closed loop with the in-process plant, the controller being an FMU.
struct Loop {
    s: Scenario,
    plant: Uuv,
    x: State,
    k: usize,
}

impl Loop {
    fn new(case: u8) -> Self {
        let s = Scenario::case(case).unwrap();
        Self {
            plant: s.controller.uuv().unwrap(),
            x: State::from(s.uuv0),
            s,
            k: 0,
        }
    }

    fn t(&self) -> f64 {
        self.k as f64 * self.s.dt()
    }

    /// One 0.01 s step: inputs (as `edit` changes them) in, thrust out, plant on.
    fn step_with(
        &mut self,
        c: &Instance,
        edit: impl Fn(&mut [f64; 8], &mut [f64; 6]),
    ) -> (Status, Vec<u64>) {
        let mut x: [f64; 8] = self.x.into();
        let mut hov = hov_at(&self.s, self.t());
        edit(&mut x, &mut hov);
        assert_eq!(c.set(&UUV, &x), Status::Ok);
        assert_eq!(c.set(&HOV, &hov), Status::Ok);
        let st = c.step(self.t(), self.s.dt());
        let out = outputs(c);
        let u = thrust_of(c);
        self.x = self
            .plant
            .rk4(&self.x, &u, &self.s.disturbance(&self.x), self.s.dt());
        self.k += 1;
        (st, out)
    }

    fn step(&mut self, c: &Instance) -> Vec<u64> {
        let (st, out) = self.step_with(c, |_, _| {});
        assert_eq!(st, Status::Ok, "{:?}", c.take_log());
        out
    }

    fn run(&mut self, c: &Instance, n: usize) -> Vec<u64> {
        (0..n).flat_map(|_| self.step(c)).collect()
    }
}

#[test]
fn archive_layout_and_model_description() {
    let fmu = Fmu::controller();
    fmu.assert_layout("etqmpc");
    let md = &fmu.model_description;
    assert!(md.contains(r#"canSerializeFMUstate="true""#));
    let names = || {
        UUV.iter()
            .chain(&HOV)
            .chain(&REALS_OUT)
            .chain(&COUNTERS)
            .copied()
    };
    fmu.assert_documented(names());
    for n in names() {
        fmu.vr(n);
    }
    for n in ["controller", "Ts", "N", "sigma", "Td", "thrustMax"] {
        assert!(md.contains(&format!(r#"name="{n}" valueReference"#)), "{n}");
    }
    for n in ["quant.xmin", "quant.delta", "quantize", "quant.frame"] {
        fmu.vr(n);
    }
}

#[test]
fn full_call_sequence() {
    let s = Scenario::case(1).unwrap();
    let c = controller("seq", &s);
    // After initialization: no command yet, the reference at the start.
    let plan = DockingController::new(
        ControllerKind::Etqmpc,
        &s.controller,
        &State::from(s.uuv0),
        &s.dock,
    )
    .unwrap();
    let x_d0: [f64; 8] = plan.plan().reference(0.0).into();
    let (_, r) = c.get(&REALS_OUT);
    assert_eq!(&r[..10], &[0.0; 10]);
    assert_eq!(&r[10..], &x_d0);
    let mut lp = Loop::new(1);
    let first = lp.run(&c, 100);
    let (_, n) = c.get_int(&["solves"]);
    assert!(n[0] > 0);
    assert_eq!(c.terminate(), Status::Ok);
    assert_eq!(
        c.get_int(&["solves"]),
        (Status::Ok, n),
        "readable after Terminate"
    );
    assert!(c.take_log().iter().all(|l| l.status == Status::Ok));
    // Reset, initialize again: the same run.
    unsafe { assert_eq!((c.api().reset)(c.c), Status::Ok) };
    c.setup(0.0);
    c.enter_init();
    c.set(&UUV, &s.uuv0);
    c.set(&HOV, &hov_at(&s, 0.0));
    assert_eq!(c.exit_init(), Status::Ok);
    assert_eq!(Loop::new(1).run(&c, 100), first);
}

/// `ref.*` are InitialUnknowns, so a master may read them in Initialization Mode:
/// they give the reference at the start, planned from what is set so far, and
/// follow a changed input. Reading them changes nothing in the run.
#[test]
fn the_reference_reads_in_initialization_mode() {
    let s = Scenario::case(1).unwrap();
    let x_d0: [f64; 8] = DockingController::new(
        ControllerKind::Etqmpc,
        &s.controller,
        &State::from(s.uuv0),
        &s.dock,
    )
    .unwrap()
    .plan()
    .reference(0.0)
    .into();
    let reference = |c: &Instance| {
        let (st, r) = c.get(&REALS_OUT);
        assert_eq!(st, Status::Ok, "{:?}", c.take_log());
        assert_eq!(&r[..10], &[0.0; 10], "no command before the first step");
        r[10..].to_vec()
    };
    let c = Instance::new(Fmu::controller(), "init-ref");
    assert_eq!(c.setup(0.0), Status::Ok);
    assert_eq!(c.enter_init(), Status::Ok);
    assert_eq!(c.set(&UUV, &s.uuv0), Status::Ok);
    assert_eq!(c.set(&HOV, &hov_at(&s, 0.0)), Status::Ok);
    // Bit for bit the reference after exitInit (`full_call_sequence`).
    assert_eq!(reference(&c), x_d0);
    // A state saved here holds no run yet and restores.
    let state = c.get_state();
    // Another start, another reference: it starts at the UUV's heading (the
    // planner starts the reference at the UUV's pose, SPEC §4), to the Bezier
    // evaluation's rounding; the old reference would be 0.2 rad off.
    let mut x0 = s.uuv0;
    x0[3] += 0.2;
    assert_eq!(c.set(&UUV, &x0), Status::Ok);
    let moved = reference(&c);
    assert!(
        (moved[3] - x0[3]).abs() < 1e-12,
        "{} against {}",
        moved[3],
        x0[3]
    );
    // Parameters that cannot be planned: 0, as before any plan; exitInit names them.
    assert_eq!(c.set_int(&["N"], &[0]), Status::Ok);
    assert_eq!(reference(&c), [0.0; 8]);
    assert_eq!(
        c.set_int(&["N"], &[s.controller.nmpc.horizon as i32]),
        Status::Ok
    );
    assert_eq!(reference(&c), moved);
    assert_eq!(c.set_state(state), Status::Ok, "{:?}", c.take_log());
    c.free_state(state);
    assert_eq!(reference(&c), x_d0);
    assert_eq!(c.exit_init(), Status::Ok, "{:?}", c.take_log());
    assert_eq!(reference(&c), x_d0);
    // The run is the one of an instance never read in Initialization Mode.
    let fresh = controller("init-ref-fresh", &s);
    assert_eq!(Loop::new(1).run(&c, 100), Loop::new(1).run(&fresh, 100));
}

#[test]
fn calls_in_a_wrong_state_fail_and_the_instance_survives() {
    let s = Scenario::case(1).unwrap();
    let c = Instance::new(Fmu::controller(), "wrong");
    assert_eq!(c.step(0.0, 0.01), Status::Error, "DoStep before init");
    assert_eq!(
        c.exit_init(),
        Status::Error,
        "exitInit outside InitializationMode"
    );
    assert!(c.take_log()[0].message.contains("illegal call sequence"));
    let c = controller("wrong2", &s);
    assert_eq!(c.set(&["sigma"], &[0.1]), Status::Error, "fixed after init");
    let c = controller("wrong3", &s);
    assert_eq!(c.set_int(&["N"], &[7]), Status::Error);
    let c = controller("wrong4", &s);
    assert_eq!(c.enter_init(), Status::Error);
    let c = controller("wrong5", &s);
    assert_eq!(c.terminate(), Status::Ok);
    assert_eq!(c.step(0.0, 0.01), Status::Error, "DoStep after Terminate");
    assert_eq!(c.terminate(), Status::Error, "Terminate twice");
    assert_eq!(c.get_int(&["solves"]).0, Status::Ok);
}

#[test]
fn instantiate_rejects_a_wrong_guid() {
    let fmu = Fmu::controller();
    let wrong = fmu.guid.replace(|ch: char| ch.is_ascii_hexdigit(), "0");
    let (inst, log) = Instance::try_new(fmu, "guid", &wrong, FMI2_CO_SIMULATION);
    assert!(inst.is_none());
    assert!(log[0].message.contains("GUID"), "{log:?}");
    let plant_guid = &Fmu::plant().guid;
    assert!(
        Instance::try_new(fmu, "guid2", plant_guid, FMI2_CO_SIMULATION)
            .0
            .is_none()
    );
    assert!(Instance::try_new(fmu, "me", &fmu.guid, FMI2_MODEL_EXCHANGE)
        .0
        .is_none());
}

#[test]
fn bad_value_references_fail() {
    let s = Scenario::case(1).unwrap();
    let c = controller("vr", &s);
    assert_eq!(c.set_vr(&[9999], &[1.0]), Status::Error);
    assert!(c.take_log()[0].message.contains("9999"));
    let c = controller("vr2", &s);
    assert_eq!(
        c.set(&["thrust[1]"], &[1.0]),
        Status::Error,
        "outputs are not settable"
    );
    let c = controller("vr3", &s);
    let vr = [c.fmu.vr("uuv.x")];
    let mut i = [0];
    unsafe {
        assert_eq!(
            (c.api().get_integer)(c.c, vr.as_ptr(), 1, i.as_mut_ptr()),
            Status::Error,
            "a Real read as Integer"
        );
    }
    let c = controller("vr4", &s);
    let vr = [c.fmu.vr("solves")];
    let mut b = [0];
    unsafe {
        assert_eq!(
            (c.api().get_boolean)(c.c, vr.as_ptr(), 1, b.as_mut_ptr()),
            Status::Error
        );
    }
    let c = controller("vr5", &s);
    assert_eq!(
        c.get_vr(&[c.fmu.vr("solves")]).0,
        Status::Error,
        "an Integer read as Real"
    );
}

#[test]
fn fmu_state_get_set_and_serialize_reproduce_bit_for_bit() {
    let s = Scenario::case(2).unwrap();
    let c = controller("state", &s);
    let mut lp = Loop::new(2);
    lp.run(&c, 80);
    let (x80, k80) = (lp.x, lp.k);
    let st = c.get_state();
    let first = lp.run(&c, 120);
    let resume = |c: &Instance| {
        let mut lp = Loop::new(2);
        lp.x = x80;
        lp.k = k80;
        lp.run(c, 120)
    };
    assert_eq!(c.set_state(st), Status::Ok);
    assert_eq!(resume(&c), first, "set FMU state, same instance");

    let blob = c.serialize(st);
    // Into an instance initialized from other inputs (the controller is re-planned
    // from the stored ones), one initialized alike, and one never initialized.
    let mut other = s.uuv0;
    other[0] = 1.0;
    let targets = [
        try_controller("state-other", &s, &other, |_| {}).0,
        controller("state-same", &s),
        Instance::new(Fmu::controller(), "state-fresh"),
    ];
    for t in &targets {
        t.restore(&blob);
        assert_eq!(resume(t), first, "deserialized into {:?}", t.c);
    }
    // A truncated blob is refused.
    let (refused, st3) = c.deserialize(&blob[..blob.len() - 3]);
    assert_eq!(refused, Status::Error);
    assert!(st3.is_none());
    c.free_state(st);
}

#[test]
fn four_instances_in_four_threads_match_one() {
    let one = Loop::new(1).run(&controller("single", &Scenario::case(1).unwrap()), 300);
    let handles: Vec<_> = (0..4)
        .map(|i| {
            std::thread::spawn(move || {
                let c = controller(&format!("thread{i}"), &Scenario::case(1).unwrap());
                Loop::new(1).run(&c, 300)
            })
        })
        .collect();
    for h in handles {
        assert_eq!(h.join().unwrap(), one);
    }
}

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
    set: impl Fn(&mut controller::nmpc::NmpcSettings),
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
fn boolean_parameter_flipped(
    name: &str,
    field: fn(&mut controller::nmpc::NmpcSettings) -> &mut bool,
) {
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
    // Off at Case I's N = 5 by default (from N = 8); switched on for every N here.
    let nmpc = Scenario::case(1).unwrap().controller.nmpc;
    assert_eq!(nmpc.horizon, 5);
    assert!(!nmpc.first_qp_active_set());
    min_horizon_parameter_at_always("nmpc.qpFirstActiveSetMinHorizon", |n| {
        &mut n.qp_first_active_set_min_horizon
    });
}

#[test]
fn the_law_warm_start_parameter_equals_the_scenario_runners() {
    // Off at Case I's N = 5 by default (from N = 10); switched on for every N here.
    let nmpc = Scenario::case(1).unwrap().controller.nmpc;
    assert!(!nmpc.law_warm_start());
    min_horizon_parameter_at_always("nmpc.lawWarmStartMinHorizon", |n| {
        &mut n.law_warm_start_min_horizon
    });
}

#[test]
fn the_adjoint_iterations_parameter_equals_the_scenario_runners() {
    // Off at Case I's N = 5 by default (from N = 10); switched on for every N here.
    let nmpc = Scenario::case(1).unwrap().controller.nmpc;
    assert!(!nmpc.adjoint_iterations());
    min_horizon_parameter_at_always("nmpc.adjointIterationsMinHorizon", |n| {
        &mut n.adjoint_iterations_min_horizon
    });
}

/// A `*MinHorizon` parameter at `MIN_HORIZON_ALWAYS` (its feature on at every
/// N) against the scenario runner with the setting `field` alike
/// ([`parameter_equals_the_scenario_runners`]).
fn min_horizon_parameter_at_always(
    name: &str,
    field: fn(&mut controller::nmpc::NmpcSettings) -> &mut usize,
) {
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

#[test]
fn a_step_that_is_not_a_multiple_of_ts_fails_with_a_reason() {
    let s = Scenario::case(1).unwrap();
    let c = controller("h015", &s);
    let mut lp = Loop::new(1);
    lp.run(&c, 10);
    let saved = c.get_state();
    let before = outputs(&c);
    assert_eq!(c.step(lp.t(), 0.015), Status::Error);
    let log = c.take_log();
    assert!(
        log[0]
            .message
            .contains("not a positive integer multiple of Ts"),
        "{log:?}"
    );
    // Nothing changed; the instance is in the error state of the standard (only
    // get, FMU state, reset and free remain): Terminate is refused as an illegal
    // call, the previous state can be restored and stepped, and free works.
    assert_eq!(outputs(&c), before);
    assert_eq!(c.terminate(), Status::Error);
    assert_eq!(c.set_state(saved), Status::Ok);
    assert_eq!(lp.step_with(&c, |_, _| {}).0, Status::Ok);
    assert_eq!(c.terminate(), Status::Ok);
    c.free_state(saved);
    // The same with a zero and a negative step: refused.
    let c = controller("h0", &s);
    assert_eq!(c.step(0.0, 0.0), Status::Error);
    // `c` drops: fmi2FreeInstance after the error.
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

#[test]
fn invalid_parameters_fail_at_exit_init_naming_the_parameter() {
    let s = Scenario::case(1).unwrap();
    type Setter = fn(&Instance) -> Status;
    let cases: [(&str, Setter); 12] = [
        ("`link.loss`", |c| c.set(&["link.loss"], &[1.5])),
        ("`link.latency`", |c| c.set(&["link.latency"], &[-0.1])),
        ("`sigma`", |c| c.set(&["sigma"], &[0.0])),
        ("`sigma`", |c| c.set(&["sigma"], &[-1.0])),
        ("`N`", |c| c.set_int(&["N"], &[0])),
        ("`Ts`", |c| c.set(&["Ts"], &[0.0])),
        ("`thrustMax`", |c| c.set(&["thrustMax"], &[0.0])),
        // Upper bounds too: 1e300 failed every solve, a Td of 1e5 s took 33 s to plan.
        (
            "`thrustMax` (thrusters.u_max): must be in (0, 1000000], got 1e300",
            |c| c.set(&["thrustMax"], &[1e300]),
        ),
        ("`Td` (planner.td): must be in (0, 3600], got 100000", |c| {
            c.set(&["Td"], &[1e5])
        }),
        ("`controller`", |c| c.set_int(&["controller"], &[3])),
        ("`quant.frame`", |c| c.set_int(&["quant.frame"], &[7])),
        ("`uuv.z`", |c| c.set(&["uuv.z"], &[f64::NAN])),
    ];
    for (name, set) in cases {
        let (c, st) = try_controller(name, &s, &s.uuv0, |c| assert_eq!(set(c), Status::Ok));
        assert_eq!(st, Status::Error, "{name}");
        let log = c.take_log();
        assert!(
            log.iter().any(|l| l.message.contains(name)),
            "{name}: {log:?}"
        );
        assert_eq!(c.step(0.0, 0.01), Status::Error);
        // An importer that steps on after the error (ecos does) still logs why.
        let later = c.take_log();
        assert!(
            later
                .iter()
                .any(|l| l.message.contains("illegal call sequence")
                    && l.message
                        .contains("an earlier error put it in: fmi2ExitInitializationMode: ")
                    && l.message.contains(name)),
            "{name}: {later:?}"
        );
    }
}

#[test]
fn a_non_finite_sample_is_lost_with_a_warning_and_the_next_one_used() {
    let s = Scenario::case(1).unwrap();
    let c = controller("nan", &s);
    let x0 = State::from(s.uuv0);
    let mut inproc =
        DockingController::new(ControllerKind::Etqmpc, &s.controller, &x0, &s.dock).unwrap();
    let mut lp = Loop::new(1);
    for k in 0..200 {
        let bad = k == 50 || k == 120;
        let (xt, t) = (lp.x, lp.t());
        let (st, out) = lp.step_with(&c, |x, hov| {
            if k == 50 {
                x[0] = f64::NAN;
            }
            if k == 120 {
                hov[3] = f64::INFINITY;
            }
        });
        let mut xm = xt;
        let mut dock = s.dock_state(t);
        if k == 50 {
            xm[0] = f64::NAN;
        }
        if k == 120 {
            dock.pose[3] = f64::INFINITY;
        }
        let want = inproc.step(t, &xm, &dock);
        let got: Vec<f64> = out[..6].iter().map(|&b| f64::from_bits(b)).collect();
        assert_eq!(got, want.thrust.as_slice(), "tick {k}");
        assert!(out[..18].iter().all(|&b| f64::from_bits(b).is_finite()));
        if bad {
            assert_eq!(st, Status::Warning);
            let log = c.take_log();
            let what = if k == 50 { "uuv.x" } else { "hov.psi" };
            assert!(
                log.iter()
                    .any(|l| l.status == Status::Warning && l.message.contains(what)),
                "{log:?}"
            );
        } else {
            assert_eq!(st, Status::Ok);
        }
    }
    assert_eq!(c.get_int(&["rejectedSamples"]).1, [2]);
    assert!(lp.x.iter().all(|v| v.is_finite()));
}

/// Runs Case I for 600 ticks with one instance given the headings as they are
/// and one given `uuv.psi + uuv_turns 2 pi`, `hov.psi + hov_turns 2 pi`; returns
/// the largest thrust difference, the largest wrench (`tau.*`) difference and
/// whether every output bit agreed.
fn shifted_headings(uuv_turns: f64, hov_turns: f64) -> (f64, f64, bool) {
    let s = Scenario::case(1).unwrap();
    let plain = controller("psi", &s);
    let mut x0 = s.uuv0;
    x0[3] += uuv_turns * 2.0 * PI;
    let (shifted, st) = try_controller("psi+2pi", &s, &x0, |c| {
        c.set(&["hov.psi"], &[hov_at(&s, 0.0)[3] + hov_turns * 2.0 * PI]);
    });
    assert_eq!(st, Status::Ok);
    let mut lp = Loop::new(1);
    let (mut du, mut dtau, mut same) = (0.0_f64, 0.0_f64, true);
    for _ in 0..600 {
        let (x, t) = (lp.x, lp.t());
        let a = lp.step(&plain);
        let mut xs: [f64; 8] = x.into();
        xs[3] += uuv_turns * 2.0 * PI;
        let mut hov = hov_at(&s, t);
        hov[3] += hov_turns * 2.0 * PI;
        shifted.set(&UUV, &xs);
        shifted.set(&HOV, &hov);
        assert_eq!(shifted.step(t, s.dt()), Status::Ok);
        let b = outputs(&shifted);
        same &= a == b;
        let diff = |i: usize| (f64::from_bits(a[i]) - f64::from_bits(b[i])).abs();
        du = (0..6).map(diff).fold(du, f64::max);
        dtau = (6..10).map(diff).fold(dtau, f64::max);
    }
    (du, dtau, same)
}

#[test]
fn headings_wrapped_or_not_give_identical_commands() {
    for turns in [1.0, -1.0, 3.0] {
        // The UUV heading, wrapped by the FMU, gives bit-identical commands.
        assert_eq!(
            shifted_headings(turns, 0.0),
            (0.0, 0.0, true),
            "uuv.psi + {turns} 2pi"
        );
        // The dock heading + 2 pi k has lost its last bits in the master's
        // addition (1 ulp of 2 pi, 9e-16 rad), which moves the planned reference by
        // that much; the NMPC answers to its QP tolerance (measured: at most 0.011 N
        // in a thruster, 0.023 N in the wrench), far below a newton. An unwrapped
        // heading would change the commands by hundreds of newtons, and the
        // contraction-rate SQP stop that was tried moved them by 2.3 N.
        let (du, dtau, _) = shifted_headings(0.0, turns);
        assert!(du < 0.05, "hov.psi + {turns} 2pi: thrust differs by {du} N");
        assert!(
            dtau < 0.05,
            "hov.psi + {turns} 2pi: wrench differs by {dtau}"
        );
    }
}
