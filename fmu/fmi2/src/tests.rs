//! Glue tests on a small model, calling the generic entry points directly (the
//! exported-symbol level is tested against the packed plant in `fmu/tests`).

use crate::entry as e;
use crate::state::{FmiState, Func};
use crate::types::*;
use crate::vars::Variable;
use crate::{xml, DefaultExperiment, Log, Model, ModelInfo};
use serde::{Deserialize, Serialize};
use std::ffi::CString;

#[derive(Default, Serialize, Deserialize)]
struct Toy {
    u: f64,
    y: f64,
    gain: f64,
    n: i32,
    on: bool,
    crash: bool,
}

impl Model for Toy {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "toy",
        model_name: "toy",
        description: "y' = gain * u & <test>",
        version: "1",
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 1.0,
            step_size: 0.1,
        },
    };

    fn variables() -> Vec<Variable<Self>> {
        vec![
            Variable::real("u", |m: &mut Self| &mut m.u)
                .input()
                .unit("m"),
            Variable::real("y", |m: &mut Self| &mut m.y)
                .output()
                .unit("m"),
            Variable::real("gain", |m: &mut Self| &mut m.gain).tunable(),
            Variable::integer("n", |m: &mut Self| &mut m.n).parameter(),
            Variable::boolean("on", |m: &mut Self| &mut m.on).input(),
            Variable::boolean("crash", |m: &mut Self| &mut m.crash).parameter(),
        ]
    }

    fn new() -> Self {
        Self {
            gain: 2.0,
            n: 3,
            ..Self::default()
        }
    }

    fn exit_initialization(&mut self, log: &mut Log) -> Result<(), String> {
        log.info("initialized");
        Ok(())
    }

    fn do_step(&mut self, _t: f64, h: f64, _log: &mut Log) -> Result<(), String> {
        assert!(!self.crash, "crash requested");
        self.y += self.gain * self.u * h;
        Ok(())
    }

    fn save_state(&self) -> Result<Vec<u8>, String> {
        crate::blob::to_bytes(self)
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        *self = crate::blob::from_bytes(bytes)?;
        Ok(())
    }
}

fn callbacks() -> CallbackFunctions {
    CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    }
}

fn new_toy() -> fmi2Component {
    let guid = CString::new(xml::guid(&Toy::variables())).unwrap();
    let cb = callbacks();
    let c = unsafe {
        e::instantiate::<Toy>(
            c"t".as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            std::ptr::null(),
            &cb,
            0,
            0,
        )
    };
    assert!(!c.is_null());
    c
}

fn state(c: fmi2Component) -> FmiState {
    unsafe { e::state_of::<Toy>(c) }.unwrap()
}

/// A fresh instance driven into `s` (one of the states a synchronous CS FMU reaches).
fn toy_in(s: FmiState) -> fmi2Component {
    let c = new_toy();
    unsafe {
        if s != FmiState::Instantiated {
            assert_eq!(e::enter_initialization_mode::<Toy>(c), Status::Ok);
        }
        if matches!(s, FmiState::StepComplete | FmiState::Terminated) {
            assert_eq!(e::exit_initialization_mode::<Toy>(c), Status::Ok);
        }
        if s == FmiState::Terminated {
            assert_eq!(e::terminate::<Toy>(c), Status::Ok);
        }
    }
    assert_eq!(state(c), s);
    c
}

/// Calls `f` with valid arguments (empty value-reference lists, a real FMU state).
unsafe fn call(c: fmi2Component, f: Func) -> Status {
    let mut fs: fmi2FMUstate = std::ptr::null_mut();
    let mut blob = vec![0 as fmi2Byte; 0];
    if matches!(
        f,
        Func::SetFMUstate
            | Func::SerializedFMUstateSize
            | Func::SerializeFMUstate
            | Func::DeSerializeFMUstate
    ) {
        // Preparation allowed in every reachable state.
        unsafe {
            assert_eq!(e::get_fmu_state::<Toy>(c, &mut fs), Status::Ok);
            let mut n = 0;
            assert_eq!(
                e::serialized_fmu_state_size::<Toy>(c, fs, &mut n),
                Status::Ok
            );
            blob.resize(n, 0);
            assert_eq!(
                e::serialize_fmu_state::<Toy>(c, fs, blob.as_mut_ptr(), n),
                Status::Ok
            );
        }
    }
    let vr = std::ptr::null();
    let mut r = 0.0;
    let mut i = 0;
    let mut st = Status::Ok;
    let mut s: fmi2String = std::ptr::null();
    let mut size = 0;
    unsafe {
        match f {
            Func::GetTypesPlatform | Func::GetVersion | Func::Instantiate | Func::FreeInstance => {
                unreachable!()
            }
            Func::SetDebugLogging => e::set_debug_logging::<Toy>(c, 1, 0, std::ptr::null()),
            Func::SetupExperiment => e::setup_experiment::<Toy>(c, 0, 0.0, 0.0, 0, 0.0),
            Func::EnterInitializationMode => e::enter_initialization_mode::<Toy>(c),
            Func::ExitInitializationMode => e::exit_initialization_mode::<Toy>(c),
            Func::Terminate => e::terminate::<Toy>(c),
            Func::Reset => e::reset::<Toy>(c),
            Func::GetReal => e::get_real::<Toy>(c, vr, 0, std::ptr::null_mut()),
            Func::GetInteger => e::get_integer::<Toy>(c, vr, 0, std::ptr::null_mut()),
            Func::GetBoolean => e::get_boolean::<Toy>(c, vr, 0, std::ptr::null_mut()),
            Func::GetString => e::get_string::<Toy>(c, vr, 0, std::ptr::null_mut()),
            Func::SetReal => e::set_real::<Toy>(c, vr, 0, std::ptr::null()),
            Func::SetInteger => e::set_integer::<Toy>(c, vr, 0, std::ptr::null()),
            Func::SetBoolean => e::set_boolean::<Toy>(c, vr, 0, std::ptr::null()),
            Func::SetString => e::set_string::<Toy>(c, vr, 0, std::ptr::null()),
            Func::GetFMUstate => e::get_fmu_state::<Toy>(c, &mut fs),
            Func::SetFMUstate => e::set_fmu_state::<Toy>(c, fs),
            Func::FreeFMUstate => e::free_fmu_state::<Toy>(c, &mut fs),
            Func::SerializedFMUstateSize => e::serialized_fmu_state_size::<Toy>(c, fs, &mut size),
            Func::SerializeFMUstate => {
                e::serialize_fmu_state::<Toy>(c, fs, blob.as_mut_ptr(), blob.len())
            }
            Func::DeSerializeFMUstate => {
                let mut out = std::ptr::null_mut();
                e::deserialize_fmu_state::<Toy>(c, blob.as_ptr(), blob.len(), &mut out)
            }
            Func::GetDirectionalDerivative => e::get_directional_derivative::<Toy>(
                c,
                vr,
                0,
                vr,
                0,
                std::ptr::null(),
                std::ptr::null_mut(),
            ),
            Func::SetRealInputDerivatives => {
                e::set_real_input_derivatives::<Toy>(c, vr, 0, std::ptr::null(), std::ptr::null())
            }
            Func::GetRealOutputDerivatives => e::get_real_output_derivatives::<Toy>(
                c,
                vr,
                0,
                std::ptr::null(),
                std::ptr::null_mut(),
            ),
            Func::DoStep => e::do_step::<Toy>(c, 0.0, 0.1, 0),
            Func::CancelStep => e::cancel_step::<Toy>(c),
            Func::GetStatus => e::get_status::<Toy>(c, FMI2_DO_STEP_STATUS, &mut st),
            Func::GetRealStatus => e::get_real_status::<Toy>(c, FMI2_LAST_SUCCESSFUL_TIME, &mut r),
            Func::GetIntegerStatus => e::get_integer_status::<Toy>(c, FMI2_DO_STEP_STATUS, &mut i),
            Func::GetBooleanStatus => e::get_boolean_status::<Toy>(c, FMI2_TERMINATED, &mut i),
            Func::GetStringStatus => e::get_string_status::<Toy>(c, FMI2_PENDING_STATUS, &mut s),
        }
    }
}

#[test]
fn every_function_in_every_reachable_state_obeys_the_table() {
    use FmiState::*;
    let unsupported = [
        Func::GetDirectionalDerivative,
        Func::SetRealInputDerivatives,
        Func::GetRealOutputDerivatives,
    ];
    for f in Func::ALL {
        if matches!(
            f,
            Func::GetTypesPlatform | Func::GetVersion | Func::Instantiate | Func::FreeInstance
        ) {
            continue;
        }
        for s in [Instantiated, InitializationMode, StepComplete, Terminated] {
            let c = toy_in(s);
            let status = unsafe { call(c, f) };
            let ctx = format!("{} in {s:?}: {status:?}", f.name());
            if !f.allowed_in(s) {
                assert_eq!(status, Status::Error, "{ctx}");
                assert_eq!(state(c), s, "{ctx}: an illegal call must not change state");
            } else if unsupported.contains(&f) {
                assert_eq!(status, Status::Error, "{ctx}");
                assert_eq!(state(c), Terminated, "{ctx}: an error terminates");
            } else {
                assert!(
                    matches!(status, Status::Ok | Status::Discard),
                    "{ctx}: allowed call failed"
                );
            }
            unsafe { e::free_instance::<Toy>(c) };
        }
    }
}

#[test]
fn panic_becomes_fatal_and_nothing_else_is_allowed() {
    let c = new_toy();
    unsafe {
        let vr = [5u32];
        assert_eq!(
            e::set_boolean::<Toy>(c, vr.as_ptr(), 1, [1].as_ptr()),
            Status::Ok
        );
        e::enter_initialization_mode::<Toy>(c);
        e::exit_initialization_mode::<Toy>(c);
        // Keep the default panic hook quiet for this deliberate panic.
        let hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let s = e::do_step::<Toy>(c, 0.0, 0.1, 0);
        std::panic::set_hook(hook);
        assert_eq!(s, Status::Fatal);
        assert_eq!(state(c), FmiState::Fatal);
        let mut y = 0.0;
        assert_eq!(
            e::get_real::<Toy>(c, [1].as_ptr(), 1, &mut y),
            Status::Error
        );
        assert_eq!(e::reset::<Toy>(c), Status::Error);
        assert!(stopped_by(c).unwrap().contains("crash requested"));
        e::free_instance::<Toy>(c);
    }
}

fn stopped_by(c: fmi2Component) -> Option<String> {
    unsafe { crate::instance::instance::<Toy>(c) }
        .unwrap()
        .stopped_by
        .clone()
}

#[test]
fn the_error_that_stopped_an_instance_is_kept_until_reset() {
    let c = toy_in(FmiState::StepComplete);
    unsafe {
        let (vr, mut y) = ([99u32], 0.0);
        assert_eq!(e::get_real::<Toy>(c, vr.as_ptr(), 1, &mut y), Status::Error);
        assert_eq!(state(c), FmiState::Terminated);
        let cause = stopped_by(c).expect("the error is kept");
        assert!(cause.starts_with("fmi2GetReal: "), "{cause}");
        // A normal terminate never sets it; a reset clears it.
        assert_eq!(e::reset::<Toy>(c), Status::Ok);
        assert_eq!(stopped_by(c), None);
        e::free_instance::<Toy>(c);
    }
    let c = toy_in(FmiState::Terminated);
    assert_eq!(stopped_by(c), None);
    unsafe { e::free_instance::<Toy>(c) };
}

#[test]
fn values_dispatch_through_the_table() {
    let c = toy_in(FmiState::InitializationMode);
    unsafe {
        let mut y = [0.0; 2];
        assert_eq!(
            e::set_real::<Toy>(c, [0].as_ptr(), 1, [1.5].as_ptr()),
            Status::Ok
        );
        assert_eq!(e::exit_initialization_mode::<Toy>(c), Status::Ok);
        assert_eq!(
            e::set_real::<Toy>(c, [2].as_ptr(), 1, [4.0].as_ptr()),
            Status::Ok
        );
        assert_eq!(e::do_step::<Toy>(c, 0.0, 0.5, 0), Status::Ok);
        assert_eq!(
            e::get_real::<Toy>(c, [1, 0].as_ptr(), 2, y.as_mut_ptr()),
            Status::Ok
        );
        assert_eq!(y, [3.0, 1.5]);
        let mut n = [0];
        assert_eq!(
            e::get_integer::<Toy>(c, [3].as_ptr(), 1, n.as_mut_ptr()),
            Status::Ok
        );
        assert_eq!(n, [3]);
        // A batch with one bad entry writes nothing.
        let vr = [0u32, 1];
        assert_eq!(
            e::set_real::<Toy>(c, vr.as_ptr(), 2, [9.0, 9.0].as_ptr()),
            Status::Error
        );
        assert_eq!(
            e::get_real::<Toy>(c, [0].as_ptr(), 1, y.as_mut_ptr()),
            Status::Ok
        );
        assert_eq!(y[0], 1.5);
        e::free_instance::<Toy>(c);
    }
}

#[test]
fn guid_is_stable_and_tracks_the_table() {
    let g = xml::guid(&Toy::variables());
    assert_eq!(g, xml::guid(&Toy::variables()));
    // Pinned: a change here means every packed modelDescription changes too.
    assert_eq!(g, "{aca8f6d9-b200-2bb2-ec99-2b5b92ee9db2}");
    let mut vars = Toy::variables();
    vars[2] = Variable::real("gain", |m: &mut Toy| &mut m.gain).parameter();
    assert_ne!(
        xml::guid(&vars),
        g,
        "variability change must change the GUID"
    );
    assert_eq!(xml::guid_of("").len(), 38);
}

/// A small XML well-formedness check: balanced tags, quoted attributes, one root.
fn well_formed(x: &str) -> Result<(), String> {
    let mut stack: Vec<&str> = Vec::new();
    let mut rest = x.trim_start();
    let mut roots = 0;
    rest = rest.strip_prefix("<?xml").ok_or("no prolog")?;
    rest = &rest[rest.find("?>").ok_or("prolog")? + 2..];
    while let Some(open) = rest.find('<') {
        if stack.is_empty() && !rest[..open].trim().is_empty() {
            return Err("text outside the root".into());
        }
        let close = rest[open..].find('>').ok_or("unclosed tag")? + open;
        let tag = &rest[open + 1..close];
        if tag.contains('<') || tag.matches('"').count() % 2 != 0 {
            return Err(format!("bad tag <{tag}>"));
        }
        if let Some(name) = tag.strip_prefix('/') {
            if stack.pop() != Some(name.trim()) {
                return Err(format!("mismatched </{name}>"));
            }
        } else {
            let name = tag.split_whitespace().next().ok_or("empty tag")?;
            if stack.is_empty() {
                roots += 1;
            }
            if !tag.ends_with('/') {
                stack.push(name);
            }
        }
        rest = &rest[close + 1..];
    }
    if !stack.is_empty() || roots != 1 || !rest.trim().is_empty() {
        return Err(format!("unbalanced: {stack:?}, {roots} roots"));
    }
    let unescaped = ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
        .iter()
        .fold(x.to_string(), |s, e| s.replace(e, ""));
    if unescaped.contains('&') {
        return Err("unescaped &".into());
    }
    Ok(())
}

#[test]
fn model_description_is_well_formed_and_consistent() {
    let md = xml::model_description::<Toy>();
    well_formed(&md).unwrap();
    assert!(well_formed("<?xml ?><a><b></a></b>").is_err());
    assert!(md.contains(r#"description="y&apos; = gain * u &amp; &lt;test&gt;""#));
    for (k, v) in xml::CAPABILITIES {
        assert!(md.contains(&format!(r#"{k}="{v}""#)));
    }
    let vars = Toy::variables();
    // Every ScalarVariable's valueReference is its position; Unknown indices are
    // 1-based positions of outputs (Outputs) and calculated outputs (InitialUnknowns).
    let svs: Vec<&str> = md.split("<ScalarVariable ").skip(1).collect();
    assert_eq!(svs.len(), vars.len());
    for (i, sv) in svs.iter().enumerate() {
        assert!(sv.contains(&format!(r#"valueReference="{i}""#)));
    }
    let section = |name: &str| {
        let s = md.find(&format!("<{name}>")).unwrap();
        let e = md.find(&format!("</{name}>")).unwrap();
        md[s..e].matches("<Unknown index=").count()
    };
    assert_eq!(section("Outputs"), 1);
    assert_eq!(section("InitialUnknowns"), 1);
    assert!(md.contains(r#"<Unknown index="2" dependencies=""/>"#));
    assert!(md.contains(r#"name="u" valueReference="0" causality="input" variability="continuous"><Real unit="m" start="0.0"/>"#));
    assert!(md.contains(r#"<Integer start="3"/>"#));
    assert!(md.contains(r#"name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real unit="m"/>"#));
    let doc = xml::documentation::<Toy>();
    assert!(doc.contains("<code>gain</code>") && doc.contains("tunable"));
}

/// The glue half of the finite-time rule: a step that would carry the time past the
/// largest finite f64 is refused, so that the time a state is saved with is
/// always finite (and so restorable).
#[test]
fn a_step_ending_beyond_the_largest_finite_time_is_refused() {
    let c = new_toy();
    unsafe {
        assert_eq!(
            e::setup_experiment::<Toy>(c, 0, 0.0, 1e308, 0, 0.0),
            Status::Ok
        );
        assert_eq!(e::enter_initialization_mode::<Toy>(c), Status::Ok);
        assert_eq!(e::exit_initialization_mode::<Toy>(c), Status::Ok);
        assert_eq!(e::do_step::<Toy>(c, 1e308, 1e308, 0), Status::Error);
        let cause = stopped_by(c).unwrap();
        assert!(cause.contains("largest finite time"), "{cause}");
        e::free_instance::<Toy>(c);
    }
}

/// At the glue level: a state whose model holds NaN and -inf
/// (here an input and the output it produced) restores, bit for bit.
#[test]
fn a_state_holding_non_finite_values_restores_bit_for_bit() {
    let c = toy_in(FmiState::StepComplete);
    let nan = f64::from_bits(0x7ff8_0000_0000_1234);
    unsafe {
        let vr = [0u32, 1];
        let set = [nan, f64::NEG_INFINITY];
        assert_eq!(
            e::set_real::<Toy>(c, vr.as_ptr(), 1, set.as_ptr()),
            Status::Ok
        );
        let inst = crate::instance::instance::<Toy>(c).unwrap();
        inst.model.y = f64::NEG_INFINITY;
        let mut fs: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(e::get_fmu_state::<Toy>(c, &mut fs), Status::Ok);
        assert_eq!(
            e::set_real::<Toy>(c, vr.as_ptr(), 1, [1.0].as_ptr()),
            Status::Ok
        );
        assert_eq!(e::set_fmu_state::<Toy>(c, fs), Status::Ok);
        assert_eq!(state(c), FmiState::StepComplete);
        let mut got = [0.0; 2];
        assert_eq!(
            e::get_real::<Toy>(c, vr.as_ptr(), 2, got.as_mut_ptr()),
            Status::Ok
        );
        assert_eq!(got.map(f64::to_bits), set.map(f64::to_bits));
        assert_eq!(e::free_fmu_state::<Toy>(c, &mut fs), Status::Ok);
        e::free_instance::<Toy>(c);
    }
}
