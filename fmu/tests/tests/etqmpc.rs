//! Importer-side tests of the packed `target/fmu/etqmpc.fmu` (the controller)
//! alone: its archive and model description, the call sequence and calls out
//! of it, FMU state, threads, bad parameters and samples, headings (run
//! `make fmu` first; `make test` does). Its runs against the in-process
//! scenario runner, alone and with `uuv_plant.fmu`, are in `etqmpc_runs.rs`.

use controller::docking::{ControllerKind, DockingController};
use controller::scenario::Scenario;
use controller::State;
use fmi2::types::*;
use fmu_tests::cosim::{HOV, THRUST, UUV};
use fmu_tests::{Fmu, Instance};
use std::f64::consts::PI;

mod common;
mod controller_loop;
use common::{hov_at, try_controller};
use controller_loop::*;

#[test]
fn archive_layout_and_model_description() {
    let fmu = Fmu::controller();
    fmu.assert_layout("etqmpc");
    let md = &fmu.model_description;
    assert!(md.contains(r#"canSerializeFMUstate="true""#));
    let names = || {
        UUV.iter()
            .chain(&HOV)
            .chain(&THRUST)
            .chain(&TAU_REF)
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
    let (_, r) = c.get(&reals_out());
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
        let (st, r) = c.get(&reals_out());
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
