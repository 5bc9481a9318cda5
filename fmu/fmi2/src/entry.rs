//! The 34 FMI 2.0 Co-Simulation functions, generic over the model (the six
//! FMU-state ones in `entry/fmu_state.rs`). The [`crate::export_fmi2`] macro wraps
//! each in a `#[no_mangle] extern "C"` symbol.
//!
//! # Safety
//! Every function here has the contract of its FMI 2.0 C counterpart: `c` is null
//! or a live instance of model `M` from [`instantiate`], and pointer/length pairs
//! describe valid host memory. Null pointers with a non-zero length, unknown value
//! references and calls in the wrong state are detected and return `fmi2Error`.
#![allow(clippy::missing_safety_doc)]

use crate::instance::{
    call_logger, free, get_values, guarded, instance, set_values, slice, slice_mut, Instance,
    Outcome,
};
use crate::model::{Log, Model};
use crate::state::{FmiState, Func};
use crate::types::*;
use crate::vars::{validate, Access, VarType};
use crate::xml;
use std::ffi::{c_char, c_int, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

// The six FMU-state functions.
mod fmu_state;
pub use fmu_state::*;

pub fn get_types_platform() -> *const c_char {
    TYPES_PLATFORM.as_ptr()
}

pub fn get_version() -> *const c_char {
    VERSION.as_ptr()
}

unsafe fn str_arg<'a>(p: fmi2String) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        // SAFETY: host strings are NUL-terminated per the standard.
        unsafe { CStr::from_ptr(p) }.to_str().ok()
    }
}

pub unsafe fn instantiate<M: Model>(
    instance_name: fmi2String,
    fmu_type: c_int,
    fmu_guid: fmi2String,
    _resource_location: fmi2String,
    functions: *const CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let run = || -> fmi2Component {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-null; copied so the host may free its struct afterwards.
        let callbacks = unsafe { *functions };
        let name = match unsafe { str_arg(instance_name) } {
            Some(n) if !n.is_empty() => crate::instance::c_string(n),
            _ => {
                let anon = crate::instance::c_string(M::INFO.model_identifier);
                let msg = "fmi2Instantiate: instanceName is NULL, empty or not UTF-8";
                call_logger(&callbacks, &anon, Status::Error, "logStatusError", msg);
                return std::ptr::null_mut();
            }
        };
        let fail = |msg: String| {
            let msg = format!("fmi2Instantiate: {msg}");
            call_logger(&callbacks, &name, Status::Error, "logStatusError", &msg);
            std::ptr::null_mut()
        };
        if fmu_type != FMI2_CO_SIMULATION {
            return fail(format!(
                "fmuType {fmu_type} requested; this FMU supports only fmi2CoSimulation"
            ));
        }
        let vars = M::variables();
        if let Err(e) = validate(&vars) {
            return fail(format!("invalid variable table: {e}"));
        }
        let guid = xml::guid(&vars);
        match unsafe { str_arg(fmu_guid) } {
            Some(g) if g == guid => {}
            other => {
                return fail(format!(
                    "GUID {:?} does not match this binary's {guid}",
                    other.unwrap_or("<NULL>")
                ))
            }
        }
        let inst = Instance::<M>::new(name, callbacks, logging_on != 0, vars, guid);
        Box::into_raw(Box::new(inst)) as fmi2Component
    };
    catch_unwind(AssertUnwindSafe(run)).unwrap_or(std::ptr::null_mut())
}

pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    // Frees in any state, Fatal included (as Reference-FMUs does): nothing else
    // could release the memory.
    unsafe { free::<M>(c) }
}

pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> Status {
    unsafe {
        guarded::<M>(c, Func::SetDebugLogging, |inst| {
            let on = logging_on != 0;
            let cats = slice(categories, n, "categories[]")?;
            if cats.is_empty() {
                inst.log_events = on;
                inst.log_errors = on;
            }
            for &p in cats {
                match str_arg(p) {
                    Some("logEvents") => inst.log_events = on,
                    Some("logStatusError") => inst.log_errors = on,
                    Some(other) => return Err(format!("unknown log category `{other}`")),
                    None => return Err("a category is NULL or not UTF-8".into()),
                }
            }
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> Status {
    unsafe {
        guarded::<M>(c, Func::SetupExperiment, |inst| {
            if !start_time.is_finite() {
                return Err(format!("startTime must be finite, got {start_time}"));
            }
            if stop_time_defined != 0 && (stop_time.is_nan() || stop_time < start_time) {
                return Err(format!(
                    "stopTime {stop_time} is before startTime {start_time}"
                ));
            }
            inst.time = start_time;
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> Status {
    unsafe {
        guarded::<M>(c, Func::EnterInitializationMode, |inst| {
            inst.state = FmiState::InitializationMode;
            inst.dirty = true;
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> Status {
    unsafe {
        guarded::<M>(c, Func::ExitInitializationMode, |inst| {
            let mut log = Log::default();
            let r = inst.model.exit_initialization(&mut log);
            let status = inst.flush(Func::ExitInitializationMode, log);
            r?;
            inst.state = FmiState::StepComplete;
            inst.dirty = false;
            Ok(status)
        })
    }
}

pub unsafe fn terminate<M: Model>(c: fmi2Component) -> Status {
    unsafe {
        guarded::<M>(c, Func::Terminate, |inst| {
            inst.state = FmiState::Terminated;
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn reset<M: Model>(c: fmi2Component) -> Status {
    unsafe {
        guarded::<M>(c, Func::Reset, |inst| {
            inst.model.reset();
            inst.state = FmiState::Instantiated;
            inst.stopped_by = None;
            inst.time = 0.0;
            inst.dirty = true;
            Ok(Status::Ok)
        })
    }
}

macro_rules! getter {
    ($fn:ident, $func:ident, $ty:ident, $c:ty, $variant:ident, $conv:expr) => {
        pub unsafe fn $fn<M: Model>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *mut $c,
        ) -> Status {
            unsafe {
                guarded::<M>(c, Func::$func, |inst| {
                    let vrs = slice(vr, nvr, "vr[]")?;
                    let out = slice_mut(value, nvr, "value[]")?;
                    inst.refresh();
                    let Instance { vars, model, .. } = inst;
                    get_values(vars, model, VarType::$ty, vrs, out, |a, m| match a {
                        Access::$variant(p) => Some($conv(*p(m))),
                        _ => None,
                    })?;
                    Ok(Status::Ok)
                })
            }
        }
    };
}

macro_rules! setter {
    ($fn:ident, $func:ident, $ty:ident, $c:ty, $variant:ident, $conv:expr) => {
        pub unsafe fn $fn<M: Model>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *const $c,
        ) -> Status {
            unsafe {
                guarded::<M>(c, Func::$func, |inst| {
                    let vrs = slice(vr, nvr, "vr[]")?;
                    let vals = slice(value, nvr, "value[]")?;
                    let initialized = inst.initialized();
                    let Instance { vars, model, .. } = &mut *inst;
                    set_values(
                        vars,
                        model,
                        VarType::$ty,
                        initialized,
                        vrs,
                        vals,
                        |a, m, x| {
                            if let Access::$variant(p) = a {
                                *p(m) = $conv(x);
                            }
                        },
                    )?;
                    inst.dirty = true;
                    Ok(Status::Ok)
                })
            }
        }
    };
}

getter!(get_real, GetReal, Real, fmi2Real, Real, |x: f64| x);
getter!(
    get_integer,
    GetInteger,
    Integer,
    fmi2Integer,
    Integer,
    |x: i32| x
);
getter!(
    get_boolean,
    GetBoolean,
    Boolean,
    fmi2Boolean,
    Boolean,
    |x: bool| { x as fmi2Boolean }
);
setter!(set_real, SetReal, Real, fmi2Real, Real, |x: f64| x);
setter!(
    set_integer,
    SetInteger,
    Integer,
    fmi2Integer,
    Integer,
    |x: i32| x
);
setter!(
    set_boolean,
    SetBoolean,
    Boolean,
    fmi2Boolean,
    Boolean,
    |x: c_int| { x != 0 }
);

fn no_strings(vrs: &[fmi2ValueReference]) -> Outcome {
    match vrs.first() {
        None => Ok(Status::Ok),
        Some(vr) => Err(format!(
            "value reference {vr} is not a String variable (this model has none)"
        )),
    }
}

pub unsafe fn get_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> Status {
    unsafe {
        guarded::<M>(c, Func::GetString, |_| {
            let vrs = slice(vr, nvr, "vr[]")?;
            slice_mut(value, nvr, "value[]")?;
            no_strings(vrs)
        })
    }
}

pub unsafe fn set_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> Status {
    unsafe {
        guarded::<M>(c, Func::SetString, |_| {
            let vrs = slice(vr, nvr, "vr[]")?;
            slice(value, nvr, "value[]")?;
            no_strings(vrs)
        })
    }
}

// ---- capabilities we do not offer ------------------------------------------------

pub unsafe fn get_directional_derivative<M: Model>(
    c: fmi2Component,
    _v_unknown: *const fmi2ValueReference,
    _n_unknown: usize,
    _v_known: *const fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const fmi2Real,
    _dv_unknown: *mut fmi2Real,
) -> Status {
    unsafe {
        guarded::<M>(c, Func::GetDirectionalDerivative, |_| {
            Err("not supported: providesDirectionalDerivative=\"false\"".into())
        })
    }
}

pub unsafe fn set_real_input_derivatives<M: Model>(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> Status {
    unsafe {
        guarded::<M>(c, Func::SetRealInputDerivatives, |_| {
            Err("not supported: canInterpolateInputs=\"false\"".into())
        })
    }
}

pub unsafe fn get_real_output_derivatives<M: Model>(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> Status {
    unsafe {
        guarded::<M>(c, Func::GetRealOutputDerivatives, |_| {
            Err("not supported: maxOutputDerivativeOrder=\"0\"".into())
        })
    }
}

pub unsafe fn cancel_step<M: Model>(c: fmi2Component) -> Status {
    // Only allowed in StepInProgress, which this synchronous FMU never enters, so
    // the state check always answers (fmi2Error, "illegal call sequence").
    unsafe {
        guarded::<M>(c, Func::CancelStep, |_| {
            Err("no asynchronous step to cancel (canRunAsynchronuously=\"false\")".into())
        })
    }
}

// ---- stepping and status ---------------------------------------------------------

pub unsafe fn do_step<M: Model>(
    c: fmi2Component,
    t: fmi2Real,
    h: fmi2Real,
    _no_set_prior: fmi2Boolean,
) -> Status {
    unsafe {
        guarded::<M>(c, Func::DoStep, |inst| {
            if !(h.is_finite() && h > 0.0) {
                return Err(format!(
                    "communicationStepSize must be finite and > 0, got {h}"
                ));
            }
            if !t.is_finite() || (t - inst.time).abs() > 1e-9 * inst.time.abs().max(1.0) {
                return Err(format!(
                    "currentCommunicationPoint {t} is not the FMU's time {}",
                    inst.time
                ));
            }
            // The time stays finite, so that every state saved from here restores
            // (`blob::decode` refuses a non-finite time).
            if !(t + h).is_finite() {
                return Err(format!(
                    "the step from {t} s by {h} s ends beyond the largest finite time"
                ));
            }
            let mut log = Log::default();
            let r = inst.model.do_step(t, h, &mut log);
            let status = inst.flush(Func::DoStep, log);
            r?;
            inst.time = t + h;
            Ok(status)
        })
    }
}

/// The status kinds that only exist after an asynchronous `fmi2Pending` or a
/// `fmi2Discard` from DoStep, neither of which this FMU returns: `fmi2Discard`
/// with a logged reason (as Reference-FMUs answers).
fn unavailable<M: Model>(inst: &Instance<M>, func: Func, kind: c_int) -> Outcome {
    let what = match kind {
        FMI2_DO_STEP_STATUS => "fmi2DoStepStatus",
        FMI2_PENDING_STATUS => "fmi2PendingStatus",
        FMI2_LAST_SUCCESSFUL_TIME => "fmi2LastSuccessfulTime",
        FMI2_TERMINATED => "fmi2Terminated",
        other => return Err(format!("invalid fmi2StatusKind {other}")),
    };
    inst.log(
        Status::Discard,
        &format!(
            "{}: {what} is not available from this function: fmi2DoStep never returns fmi2Pending",
            func.name()
        ),
    );
    Ok(Status::Discard)
}

macro_rules! status_fn {
    ($fn:ident, $func:ident, $c:ty, |$inst:ident, $kind:ident, $out:ident| $known:expr) => {
        pub unsafe fn $fn<M: Model>(c: fmi2Component, kind: c_int, value: *mut $c) -> Status {
            unsafe {
                guarded::<M>(c, Func::$func, |$inst| {
                    if value.is_null() {
                        return Err("value* is NULL".into());
                    }
                    let $kind = kind;
                    let $out = &mut *value;
                    $known.unwrap_or_else(|| unavailable($inst, Func::$func, kind))
                })
            }
        }
    };
}

status_fn!(get_status, GetStatus, Status, |inst, _kind, _out| None::<
    Outcome,
>);
status_fn!(
    get_real_status,
    GetRealStatus,
    fmi2Real,
    |inst, kind, out| (kind == FMI2_LAST_SUCCESSFUL_TIME).then(|| {
        *out = inst.time;
        Ok(Status::Ok)
    })
);
status_fn!(
    get_integer_status,
    GetIntegerStatus,
    fmi2Integer,
    |inst, _kind, _out| { None::<Outcome> }
);
status_fn!(
    get_boolean_status,
    GetBooleanStatus,
    fmi2Boolean,
    |inst, kind, out| (kind == FMI2_TERMINATED).then(|| {
        // This FMU never asks the master to stop the simulation.
        *out = FMI2_FALSE;
        Ok(Status::Ok)
    })
);
status_fn!(
    get_string_status,
    GetStringStatus,
    fmi2String,
    |inst, _kind, _out| { None::<Outcome> }
);

/// Current FMI state of an instance (for tests).
///
/// # Safety
/// As the module.
pub unsafe fn state_of<M: Model>(c: fmi2Component) -> Option<FmiState> {
    unsafe { instance::<M>(c) }.map(|i| i.state)
}
