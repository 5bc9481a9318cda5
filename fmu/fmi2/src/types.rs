//! FMI 2.0 C types (`fmi2TypesPlatform.h`, `fmi2FunctionTypes.h`), written by hand
//! for the "default" platform: `fmi2Boolean` and `fmi2Integer` are C `int`,
//! `fmi2ValueReference` is `unsigned int`, `fmi2Real` is `double`.
//!
//! Enumerations that arrive *from* the host (`fmi2Type`, `fmi2StatusKind`) are taken
//! as plain `c_int` by the entry points, so an out-of-range value is an error, not
//! undefined behaviour; [`Status`] is only ever produced by us.

#![allow(non_camel_case_types)]

use std::ffi::{c_char, c_int, c_uint, c_void};

pub type fmi2Component = *mut c_void;
pub type fmi2ComponentEnvironment = *mut c_void;
pub type fmi2FMUstate = *mut c_void;
pub type fmi2ValueReference = c_uint;
pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
pub type fmi2Boolean = c_int;
pub type fmi2Char = c_char;
pub type fmi2String = *const fmi2Char;
pub type fmi2Byte = c_char;

pub const FMI2_TRUE: fmi2Boolean = 1;
pub const FMI2_FALSE: fmi2Boolean = 0;

/// `fmi2TypesPlatform` as returned by `fmi2GetTypesPlatform`.
pub const TYPES_PLATFORM: &std::ffi::CStr = c"default";
/// `fmi2Version` as returned by `fmi2GetVersion`.
pub const VERSION: &std::ffi::CStr = c"2.0";

/// `fmi2Status`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

/// `fmi2Type` values.
pub const FMI2_MODEL_EXCHANGE: c_int = 0;
pub const FMI2_CO_SIMULATION: c_int = 1;

/// `fmi2StatusKind` values.
pub const FMI2_DO_STEP_STATUS: c_int = 0;
pub const FMI2_PENDING_STATUS: c_int = 1;
pub const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;
pub const FMI2_TERMINATED: c_int = 3;

/// `fmi2CallbackLogger`: `(env, instanceName, status, category, message, ...)`, a
/// printf-style C variadic. We always call it with message `"%s"` and our text as
/// the single argument, so a `%` in our text is never interpreted.
pub type CallbackLogger = Option<
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, Status, fmi2String, fmi2String, ...),
>;
pub type CallbackAllocateMemory = Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>;
pub type CallbackFreeMemory = Option<unsafe extern "C" fn(*mut c_void)>;
pub type StepFinished = Option<unsafe extern "C" fn(fmi2ComponentEnvironment, Status)>;

/// `fmi2CallbackFunctions`. Copied into the instance at `fmi2Instantiate` (FMI 2.0.1
/// and later allow the host to free its struct after the call). We declare
/// `canNotUseMemoryManagementFunctions="true"`, so only `logger` is ever used.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct CallbackFunctions {
    pub logger: CallbackLogger,
    pub allocate_memory: CallbackAllocateMemory,
    pub free_memory: CallbackFreeMemory,
    pub step_finished: StepFinished,
    pub component_environment: fmi2ComponentEnvironment,
}

/// Signatures of the 34 Co-Simulation entry points (common + CS), for importers
/// (the test harness) that look them up with `dlsym`.
pub mod signatures {
    use super::*;
    pub type GetTypesPlatform = unsafe extern "C" fn() -> *const c_char;
    pub type GetVersion = unsafe extern "C" fn() -> *const c_char;
    pub type SetDebugLogging =
        unsafe extern "C" fn(fmi2Component, fmi2Boolean, usize, *const fmi2String) -> Status;
    pub type Instantiate = unsafe extern "C" fn(
        fmi2String,
        c_int,
        fmi2String,
        fmi2String,
        *const CallbackFunctions,
        fmi2Boolean,
        fmi2Boolean,
    ) -> fmi2Component;
    pub type FreeInstance = unsafe extern "C" fn(fmi2Component);
    pub type SetupExperiment = unsafe extern "C" fn(
        fmi2Component,
        fmi2Boolean,
        fmi2Real,
        fmi2Real,
        fmi2Boolean,
        fmi2Real,
    ) -> Status;
    pub type ComponentOnly = unsafe extern "C" fn(fmi2Component) -> Status;
    pub type GetReal = unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2Real,
    ) -> Status;
    pub type GetInteger = unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2Integer,
    ) -> Status;
    pub type GetBoolean = unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2Boolean,
    ) -> Status;
    pub type GetString = unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2String,
    ) -> Status;
    pub type SetReal = unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Real,
    ) -> Status;
    pub type SetInteger = unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Integer,
    ) -> Status;
    pub type SetBoolean = unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Boolean,
    ) -> Status;
    pub type SetString = unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2String,
    ) -> Status;
    pub type GetFMUstate = unsafe extern "C" fn(fmi2Component, *mut fmi2FMUstate) -> Status;
    pub type SetFMUstate = unsafe extern "C" fn(fmi2Component, fmi2FMUstate) -> Status;
    pub type FreeFMUstate = unsafe extern "C" fn(fmi2Component, *mut fmi2FMUstate) -> Status;
    pub type SerializedFMUstateSize =
        unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut usize) -> Status;
    pub type SerializeFMUstate =
        unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut fmi2Byte, usize) -> Status;
    pub type DeSerializeFMUstate =
        unsafe extern "C" fn(fmi2Component, *const fmi2Byte, usize, *mut fmi2FMUstate) -> Status;
    pub type GetDirectionalDerivative = unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2ValueReference,
        usize,
        *const fmi2Real,
        *mut fmi2Real,
    ) -> Status;
    pub type SetRealInputDerivatives = unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Integer,
        *const fmi2Real,
    ) -> Status;
    pub type GetRealOutputDerivatives = unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Integer,
        *mut fmi2Real,
    ) -> Status;
    pub type DoStep =
        unsafe extern "C" fn(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) -> Status;
    pub type GetStatus = unsafe extern "C" fn(fmi2Component, c_int, *mut Status) -> Status;
    pub type GetRealStatus = unsafe extern "C" fn(fmi2Component, c_int, *mut fmi2Real) -> Status;
    pub type GetIntegerStatus =
        unsafe extern "C" fn(fmi2Component, c_int, *mut fmi2Integer) -> Status;
    pub type GetBooleanStatus =
        unsafe extern "C" fn(fmi2Component, c_int, *mut fmi2Boolean) -> Status;
    pub type GetStringStatus =
        unsafe extern "C" fn(fmi2Component, c_int, *mut fmi2String) -> Status;
}
