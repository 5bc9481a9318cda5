//! Importer-side tests of the packed `target/fmu/uuv_plant.fmu` (run `make fmu`
//! first; `make test` does).

use controller::frames::ned_to_body;
use controller::{State, Thrust, Uuv, Wrench};
use fmi2::types::*;
use fmu_tests::cosim::{PLANT_IN as INPUTS, PLANT_INIT as INIT, PLANT_STATE as STATE};
use fmu_tests::{Fmu, Instance};
use nalgebra::Vector3;
use std::ffi::{c_char, CString};

const X0: [f64; 8] = [1.0, -2.0, 0.5, 0.3, 0.2, 0.0, -0.1, 0.05];
const DIST: [f64; 4] = [100.0, 100.0, 100.0, 0.0]; // SPEC §9 Case II

/// A deterministic, bounded thrust sequence exercising every DOF.
fn thrust(k: usize) -> [f64; 6] {
    let t = k as f64 * 0.01;
    std::array::from_fn(|i| {
        400.0 * (0.7 * t + i as f64).sin() * if k % 97 < 50 { 1.0 } else { -0.6 }
    })
}

fn initialized(name: &str) -> Instance {
    let inst = Instance::new(Fmu::plant(), name);
    assert_eq!(inst.setup(0.0), Status::Ok);
    assert_eq!(inst.enter_init(), Status::Ok);
    assert_eq!(inst.set(&INIT, &X0), Status::Ok);
    assert_eq!(inst.exit_init(), Status::Ok);
    inst
}

/// Steps `n` ticks of 0.01 s from step index `k0`, returning the final outputs.
fn run(inst: &Instance, k0: usize, n: usize) -> Vec<f64> {
    for k in k0..k0 + n {
        let mut u = thrust(k).to_vec();
        u.extend_from_slice(&DIST);
        assert_eq!(inst.set(&INPUTS, &u), Status::Ok);
        assert_eq!(
            inst.step(k as f64 * 0.01, 0.01),
            Status::Ok,
            "{:?}",
            inst.take_log()
        );
    }
    inst.get(&STATE).1
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn archive_layout_and_model_description() {
    let fmu = Fmu::plant();
    fmu.assert_layout("uuv_plant");
    let md = &fmu.model_description;
    assert!(md.contains(r#"canGetAndSetFMUstate="true""#));
    assert!(md.starts_with("<?xml"));
    assert_eq!(fmu.guid.len(), 38);
    fmu.assert_documented(INPUTS.iter().chain(&STATE).chain(&INIT).copied());
    unsafe {
        let v = std::ffi::CStr::from_ptr((fmu.api.get_version)());
        assert_eq!(v.to_str().unwrap(), "2.0");
        let p = std::ffi::CStr::from_ptr((fmu.api.get_types_platform)());
        assert_eq!(p.to_str().unwrap(), "default");
    }
}

#[test]
fn full_call_sequence() {
    let inst = Instance::new(Fmu::plant(), "seq");
    let a = *inst.api();
    assert_eq!(inst.setup(2.0), Status::Ok);
    assert_eq!(inst.enter_init(), Status::Ok);
    assert_eq!(inst.set(&INIT, &X0), Status::Ok);
    assert_eq!(inst.set(&["maxSubstep"], &[0.005]), Status::Ok);
    assert_eq!(inst.set(&INPUTS, &[0.0; 10]), Status::Ok);
    // InitialUnknowns in InitializationMode already show the initial state.
    assert_eq!(inst.get(&STATE), (Status::Ok, X0.to_vec()));
    assert_eq!(inst.exit_init(), Status::Ok);
    assert_eq!(inst.get(&STATE), (Status::Ok, X0.to_vec()));
    let mut t = 2.0;
    for k in 0..100 {
        let mut u = thrust(k).to_vec();
        u.extend_from_slice(&DIST);
        assert_eq!(inst.set(&INPUTS, &u), Status::Ok);
        assert_eq!(inst.step(t, 0.01), Status::Ok);
        t += 0.01;
    }
    let (s, y) = inst.get(&STATE);
    assert_eq!(s, Status::Ok);
    assert!(y.iter().all(|v| v.is_finite()));
    assert_ne!(y, X0.to_vec());
    let mut last = 0.0;
    unsafe {
        assert_eq!(
            (a.get_real_status)(inst.c, FMI2_LAST_SUCCESSFUL_TIME, &mut last),
            Status::Ok
        );
        assert_eq!(last, t);
        let mut term = 7;
        assert_eq!(
            (a.get_boolean_status)(inst.c, FMI2_TERMINATED, &mut term),
            Status::Ok
        );
        assert_eq!(term, FMI2_FALSE);
        assert_eq!((a.terminate)(inst.c), Status::Ok);
    }
    // Outputs stay readable after Terminate.
    assert_eq!(inst.get(&STATE), (Status::Ok, y));
    assert!(inst.take_log().iter().all(|l| l.status == Status::Ok));
    // `inst` drops: fmi2FreeInstance.
}

#[test]
fn calls_in_a_wrong_state_fail_and_the_instance_survives() {
    let inst = Instance::new(Fmu::plant(), "wrong-state");
    let a = *inst.api();
    let c = inst.c;
    unsafe {
        assert_eq!(inst.step(0.0, 0.01), Status::Error); // Instantiated
        assert_eq!(inst.exit_init(), Status::Error);
        assert_eq!((a.terminate)(c), Status::Error);
        assert_eq!(inst.get(&STATE).0, Status::Error); // GetReal not in Instantiated
        assert_eq!(inst.setup(0.0), Status::Ok);
        assert_eq!(inst.enter_init(), Status::Ok);
        assert_eq!(inst.setup(0.0), Status::Error); // not in InitializationMode
        assert_eq!(inst.enter_init(), Status::Error);
        assert_eq!(inst.step(0.0, 0.01), Status::Error);
        assert_eq!(inst.exit_init(), Status::Ok);
        assert_eq!(inst.enter_init(), Status::Error); // StepComplete
        assert_eq!((a.cancel_step)(c), Status::Error);
        // The illegal calls changed nothing: stepping still works.
        assert_eq!(inst.step(0.0, 0.01), Status::Ok);
        let log = inst.take_log();
        assert!(log
            .iter()
            .any(|l| l.status == Status::Error && l.message.contains("illegal call sequence")));
        assert_eq!((a.terminate)(c), Status::Ok);
        assert_eq!((a.terminate)(c), Status::Error);
        assert_eq!(inst.step(0.01, 0.01), Status::Error);
        assert_eq!(inst.set(&INPUTS[..1], &[1.0]), Status::Error);
        // Reset brings it back to Instantiated.
        assert_eq!((a.reset)(c), Status::Ok);
        assert_eq!(inst.setup(0.0), Status::Ok);
        assert_eq!(inst.enter_init(), Status::Ok);
        assert_eq!(inst.exit_init(), Status::Ok);
        assert_eq!(inst.get(&STATE), (Status::Ok, vec![0.0; 8]));
    }
}

#[test]
fn unsupported_capabilities_fail_with_a_reason() {
    let inst = initialized("caps");
    let a = *inst.api();
    let c = inst.c;
    let vr = [inst.fmu.vr("thrust[1]")];
    let order = [1];
    let mut v = [0.0];
    unsafe {
        let mut st = Status::Ok;
        assert_eq!(
            (a.get_status)(c, FMI2_DO_STEP_STATUS, &mut st),
            Status::Discard
        );
        let mut s: fmi2String = std::ptr::null();
        assert_eq!(
            (a.get_string_status)(c, FMI2_PENDING_STATUS, &mut s),
            Status::Discard
        );
        let mut i = 0;
        assert_eq!(
            (a.get_integer_status)(c, FMI2_DO_STEP_STATUS, &mut i),
            Status::Discard
        );
        assert_eq!((a.get_status)(c, 42, &mut st), Status::Error);
        assert!(inst
            .take_log()
            .iter()
            .any(|l| l.message.contains("fmi2Pending")));
    }
    let inst = initialized("caps2");
    let c = inst.c;
    unsafe {
        assert_eq!(
            (a.set_real_input_derivatives)(c, vr.as_ptr(), 1, order.as_ptr(), v.as_ptr()),
            Status::Error
        );
        assert!(inst.take_log()[0].message.contains("canInterpolateInputs"));
    }
    let inst = initialized("caps3");
    unsafe {
        let y = [inst.fmu.vr("x")];
        let (c, o) = (inst.c, order.as_ptr());
        assert_eq!(
            (a.get_real_output_derivatives)(c, y.as_ptr(), 1, o, v.as_mut_ptr()),
            Status::Error
        );
        assert!(inst.take_log()[0]
            .message
            .contains("maxOutputDerivativeOrder"));
    }
    let inst = initialized("caps4");
    unsafe {
        let (y, u) = ([inst.fmu.vr("x")], [inst.fmu.vr("thrust[1]")]);
        let dk = [1.0];
        let r = (a.get_directional_derivative)(
            inst.c,
            y.as_ptr(),
            1,
            u.as_ptr(),
            1,
            dk.as_ptr(),
            v.as_mut_ptr(),
        );
        assert_eq!(r, Status::Error);
        assert!(inst.take_log()[0]
            .message
            .contains("providesDirectionalDerivative"));
        let mut n = 0usize;
        // Nulls are errors, never crashes.
        assert_eq!(
            (a.get_fmu_state)(inst.c, std::ptr::null_mut()),
            Status::Error
        );
        let null_state = std::ptr::null_mut();
        assert_eq!(
            (a.serialized_fmu_state_size)(inst.c, null_state, &mut n),
            Status::Error
        );
        assert_eq!((a.free_instance)(std::ptr::null_mut()), ());
        assert_eq!(
            (a.do_step)(std::ptr::null_mut(), 0.0, 0.01, 0),
            Status::Error
        );
    }
}

#[test]
fn instantiate_rejects_wrong_guid_type_and_name() {
    let fmu = Fmu::plant();
    let (i, log) = Instance::try_new(
        fmu,
        "g",
        "{00000000-0000-0000-0000-000000000000}",
        FMI2_CO_SIMULATION,
    );
    assert!(i.is_none());
    assert!(log[0].message.contains("GUID"), "{log:?}");
    assert_eq!(log[0].instance, "g");
    let (i, log) = Instance::try_new(fmu, "me", &fmu.guid, FMI2_MODEL_EXCHANGE);
    assert!(i.is_none());
    assert!(log[0].message.contains("fmi2CoSimulation"));
    let (i, _) = Instance::try_new(fmu, "", &fmu.guid, FMI2_CO_SIMULATION);
    assert!(i.is_none());
    unsafe {
        let g = CString::new(fmu.guid.clone()).unwrap();
        let c = (fmu.api.instantiate)(
            c"n".as_ptr(),
            FMI2_CO_SIMULATION,
            g.as_ptr(),
            std::ptr::null(),
            std::ptr::null(),
            0,
            0,
        );
        assert!(c.is_null(), "NULL callbacks must fail");
    }
}

#[test]
fn bad_value_references_and_arguments() {
    let inst = Instance::new(Fmu::plant(), "vr");
    let a = *inst.api();
    let c = inst.c;
    assert_eq!(inst.set_vr(&[9999], &[1.0]), Status::Error);
    assert!(inst.take_log()[0].message.contains("9999"));
    let inst = initialized("vr2");
    let c2 = inst.c;
    assert_eq!(inst.get_vr(&[9999]).0, Status::Error);
    let inst = initialized("vr3");
    assert_eq!(
        inst.set(&["x"], &[1.0]),
        Status::Error,
        "outputs are not settable"
    );
    assert!(inst.take_log()[0].message.contains("`x`"));
    let inst = initialized("vr4");
    assert_eq!(
        inst.set(&["init.x"], &[1.0]),
        Status::Error,
        "fixed after init"
    );
    let inst = initialized("vr5");
    let vr = [inst.fmu.vr("x")];
    let mut i = [0];
    unsafe {
        assert_eq!(
            (a.get_integer)(inst.c, vr.as_ptr(), 1, i.as_mut_ptr()),
            Status::Error
        );
        assert!(inst.take_log()[0].message.contains("not a Integer"));
    }
    let inst = initialized("vr6");
    unsafe {
        let mut s: [fmi2String; 1] = [std::ptr::null()];
        assert_eq!(
            (a.get_string)(inst.c, vr.as_ptr(), 1, s.as_mut_ptr()),
            Status::Error
        );
        // nvr = 0 with null arrays is fine; nvr > 0 with null arrays is not.
        assert_eq!(
            (a.get_real)(inst.c, std::ptr::null(), 0, std::ptr::null_mut()),
            Status::Ok
        );
    }
    let inst = initialized("vr7");
    unsafe {
        assert_eq!(
            (a.get_real)(inst.c, std::ptr::null(), 1, std::ptr::null_mut()),
            Status::Error
        );
        assert!(inst.take_log()[0].message.contains("NULL"));
        // An error moves the instance to Terminated: stepping is refused, outputs
        // remain readable.
        assert_eq!(inst.step(0.0, 0.01), Status::Error);
        assert_eq!(inst.get(&STATE).0, Status::Ok);
    }
    let inst = initialized("vr8");
    assert_eq!(inst.step(0.0, 0.0), Status::Error);
    let inst = initialized("vr9");
    assert_eq!(
        inst.step(0.5, 0.01),
        Status::Error,
        "t must be the FMU's time"
    );
    assert!(inst.take_log()[0]
        .message
        .contains("currentCommunicationPoint"));
    let _ = (c, c2);
}

#[test]
fn non_finite_inputs_and_bad_parameters_fail_loudly() {
    let inst = initialized("nan");
    assert_eq!(inst.set(&["thrust[3]"], &[f64::NAN]), Status::Ok);
    assert_eq!(inst.step(0.0, 0.01), Status::Error);
    let log = inst.take_log();
    assert!(log[0].message.contains("thrust[3]"), "{log:?}");
    assert_eq!(
        inst.get(&STATE),
        (Status::Ok, X0.to_vec()),
        "state untouched"
    );

    let inst = Instance::new(Fmu::plant(), "param");
    inst.setup(0.0);
    inst.enter_init();
    assert_eq!(inst.set(&["maxSubstep"], &[0.0]), Status::Ok);
    assert_eq!(inst.exit_init(), Status::Error);
    assert!(inst.take_log()[0].message.contains("maxSubstep"));
    let inst = Instance::new(Fmu::plant(), "param2");
    inst.setup(0.0);
    inst.enter_init();
    inst.set(&["init.psi"], &[f64::INFINITY]);
    assert_eq!(inst.exit_init(), Status::Error);
    assert!(inst.take_log()[0].message.contains("init.psi"));
}

#[test]
fn fmu_state_get_set_and_serialize_reproduce_bit_for_bit() {
    let a = Fmu::plant().api;
    let inst = initialized("state");
    run(&inst, 0, 50);
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    unsafe { assert_eq!((a.get_fmu_state)(inst.c, &mut s), Status::Ok) };
    let first = run(&inst, 50, 100);
    unsafe { assert_eq!((a.set_fmu_state)(inst.c, s), Status::Ok) };
    let again = run(&inst, 50, 100);
    assert_eq!(bits(&first), bits(&again));

    // Serialize, restore into a second, fresh instance.
    let mut size = 0usize;
    let mut blob;
    unsafe {
        assert_eq!(
            (a.serialized_fmu_state_size)(inst.c, s, &mut size),
            Status::Ok
        );
        blob = vec![0 as c_char; size];
        assert_eq!(
            (a.serialize_fmu_state)(inst.c, s, blob.as_mut_ptr(), size - 1),
            Status::Error,
            "wrong size"
        );
    }
    // The wrong size terminated that instance; a state object is per FMU, not per
    // instance, so another instance of the same model may serialize it.
    let inst = initialized("state-b");
    unsafe {
        assert_eq!(
            (a.serialize_fmu_state)(inst.c, s, blob.as_mut_ptr(), size),
            Status::Ok
        );
        assert_eq!((a.free_fmu_state)(inst.c, &mut s), Status::Ok);
        assert!(s.is_null());
    }
    let other = initialized("state2");
    let mut s2: fmi2FMUstate = std::ptr::null_mut();
    unsafe {
        assert_eq!(
            (a.deserialize_fmu_state)(other.c, blob.as_ptr(), size, &mut s2),
            Status::Ok
        );
        assert_eq!((a.set_fmu_state)(other.c, s2), Status::Ok);
        // Re-use of an existing state object (allowed by the standard).
        assert_eq!((a.get_fmu_state)(other.c, &mut s2), Status::Ok);
        assert_eq!((a.free_fmu_state)(other.c, &mut s2), Status::Ok);
    }
    let restored = run(&other, 50, 100);
    assert_eq!(bits(&first), bits(&restored));

    // Truncated, padded and foreign blobs are errors, not crashes.
    for bad in [
        blob[..size - 1].to_vec(),
        blob[..10].to_vec(),
        [blob.clone(), vec![0]].concat(),
        vec![7 as c_char; size],
        Vec::new(),
    ] {
        let inst = initialized("state-bad");
        let mut s3: fmi2FMUstate = std::ptr::null_mut();
        unsafe {
            let p = if bad.is_empty() {
                std::ptr::null()
            } else {
                bad.as_ptr()
            };
            assert_eq!(
                (a.deserialize_fmu_state)(inst.c, p, bad.len(), &mut s3),
                Status::Error
            );
            assert!(s3.is_null());
        }
        assert!(!inst.take_log().is_empty());
    }
    // A corrupted payload byte (the header untouched but for the checksum it no
    // longer matches) is refused.
    let mut corrupt = blob.clone();
    let last = corrupt.len() - 2;
    corrupt[last] ^= 0x20;
    let inst = initialized("state-corrupt");
    let mut s4: fmi2FMUstate = std::ptr::null_mut();
    unsafe {
        assert_eq!(
            (a.deserialize_fmu_state)(inst.c, corrupt.as_ptr(), size, &mut s4),
            Status::Error
        );
        assert!(s4.is_null());
    }
    assert!(inst.take_log()[0].message.contains("checksum"));
}

#[test]
fn four_instances_in_four_threads_match_one() {
    let reference = run(&initialized("single"), 0, 500);
    let handles: Vec<_> = (0..4)
        .map(|i| {
            std::thread::spawn(move || {
                let inst = initialized(&format!("thread{i}"));
                run(&inst, 0, 500)
            })
        })
        .collect();
    for h in handles {
        assert_eq!(bits(&h.join().unwrap()), bits(&reference));
    }
}

fn in_process(n: usize, substeps: usize) -> State {
    let uuv = Uuv::default();
    let mut x = State::from_column_slice(&X0);
    let f_ned = Vector3::new(DIST[0], DIST[1], DIST[2]);
    for k in 0..n {
        let u = Thrust::from_column_slice(&thrust(k));
        for _ in 0..substeps {
            let f = ned_to_body(x[3], &f_ned);
            let tau_d = Wrench::new(f[0], f[1], f[2], DIST[3]);
            x = uuv.rk4(&x, &u, &tau_d, 0.01 / substeps as f64);
        }
    }
    x
}

#[test]
fn plant_matches_in_process_rk4_over_2000_steps() {
    let inst = initialized("rk4");
    let y = run(&inst, 0, 2000);
    let x = in_process(2000, 1);
    for i in 0..8 {
        assert!(
            (y[i] - x[i]).abs() <= 1e-12,
            "{}: {} vs {}",
            STATE[i],
            y[i],
            x[i]
        );
    }
    // The run goes somewhere: not a trivially constant state.
    assert!(x.rows(0, 3).norm() > 1.0);

    // maxSubstep = 0.0025 s: four RK4 sub-steps per 0.01 s step.
    let inst = Instance::new(Fmu::plant(), "rk4-sub");
    inst.setup(0.0);
    inst.enter_init();
    inst.set(&INIT, &X0);
    inst.set(&["maxSubstep"], &[0.0025]);
    assert_eq!(inst.exit_init(), Status::Ok);
    let y = run(&inst, 0, 300);
    let x = in_process(300, 4);
    for i in 0..8 {
        assert!(
            (y[i] - x[i]).abs() <= 1e-12,
            "{}: {} vs {}",
            STATE[i],
            y[i],
            x[i]
        );
    }
}

#[test]
fn logger_gets_our_text_through_percent_s() {
    let inst = initialized("log%d");
    let a = *inst.api();
    // A category name with printf directives: a logger fed our text as format
    // would misread (or crash on %n); we pass "%s" and the text as its argument.
    let cat = CString::new("100%s%n%d").unwrap();
    let cats = [cat.as_ptr()];
    unsafe {
        assert_eq!(
            (a.set_debug_logging)(inst.c, FMI2_TRUE, 1, cats.as_ptr()),
            Status::Error
        );
    }
    let log = inst.take_log();
    assert_eq!(log.len(), 1);
    let l = &log[0];
    assert_eq!(l.format, "%s");
    assert_eq!(l.instance, "log%d");
    assert_eq!(l.category, "logStatusError");
    assert_eq!(l.status, Status::Error);
    assert!(l.message.contains("`100%s%n%d`"), "{}", l.message);
    assert!(l.message.starts_with("fmi2SetDebugLogging:"));

    // Infos go to logEvents when enabled; disabling every category silences errors.
    let inst = initialized("quiet");
    unsafe {
        assert_eq!(
            (a.set_debug_logging)(inst.c, FMI2_FALSE, 0, std::ptr::null()),
            Status::Ok
        );
    }
    assert_eq!(inst.step(3.0, 0.01), Status::Error);
    assert!(inst.take_log().is_empty());
}
