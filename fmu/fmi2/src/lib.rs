//! Generic FMI 2.0 Co-Simulation export glue, written once for every FMU of the
//! project (after Reference-FMUs' `fmi2Functions.c` + `cosimulation.c` and
//! rust-fmi's `fmi-export` layering).
//!
//! Layers: [`types`] (C types and the 34 signatures) -> [`entry`] (the 34 functions,
//! generic over the model: null/length checks, the [`state`] table, `catch_unwind`,
//! logging, FMU state) -> [`Model`] (what a model implements) -> [`export_fmi2!`]
//! (the `#[no_mangle] extern "C"` symbols in the model's cdylib).
//!
//! # Writing a model adapter (e.g. the `etqmpc` controller FMU)
//!
//! One small crate, `crate-type = ["cdylib"]`, whose `lib.rs`:
//!
//! 1. holds the model in a struct with one plain field per FMI variable (inputs,
//!    outputs, parameters), plus whatever it needs internally;
//! 2. implements [`Model`]:
//!    - `INFO`: modelIdentifier (= archive and `.so` name), name, description,
//!      default experiment;
//!    - `variables()`: the table, one [`Variable`] per FMI variable, e.g.
//!      `Variable::real("uuv.x", |m: &mut Self| &mut m.uuv[0]).input().unit("m")`,
//!      `.output()`, `.parameter()` (fixed) or `.tunable()`, `Variable::integer`,
//!      `Variable::boolean`. The index is the value reference. Start values are
//!      whatever `new()` puts in the fields;
//!    - `new()`, `exit_initialization()` (validate parameters, naming the bad one
//!      in the `Err`), `do_step(t, h)` (inputs are already in the fields; write the
//!      outputs), `save_state()`/`load_state()` (use [`blob::to_bytes`] /
//!      [`blob::from_bytes`] on a serde struct), optionally `reset()` and
//!      `calculate_initial_unknowns()`;
//! 3. ends with `fmi2::export_fmi2!(MyModel);`
//! 4. is added to `FMUS` in the root Makefile, which packs `target/fmu/<id>.fmu`.
//!
//! Everything else (state machine, value-reference dispatch and checks, GUID,
//! `modelDescription.xml`, documentation, FMU-state blobs, logging) is here.
//! `fmu/uuv_plant/src/lib.rs` is the worked example.
//!
//! Conventions: an `Err(message)` from the model is `fmi2Error` with the message
//! logged, and the instance moves to Terminated; a panic is `fmi2Fatal` and never
//! unwinds into the host; a call in a state the table excludes is `fmi2Error`
//! ("illegal call sequence") and changes nothing.

pub mod blob;
pub mod entry;
mod instance;
pub mod model;
pub mod state;
pub mod types;
pub mod vars;
pub mod xml;

#[cfg(test)]
mod tests;

pub use model::{DefaultExperiment, Log, Model, ModelInfo};
pub use vars::{Causality, Initial, Variability, Variable};

/// Names of the non-FMI symbols every exported FMU also carries, used by
/// `fmu-pack` to write `modelDescription.xml` and `documentation/index.html` from
/// the very binary it packs. Each returns a NUL-terminated UTF-8 string owned by the
/// library (or NULL on an internal error).
pub const SYMBOL_MODEL_DESCRIPTION: &str = "fmu_glue_model_description";
pub const SYMBOL_DOCUMENTATION: &str = "fmu_glue_documentation";
/// A third helper symbol: the variable table as Markdown (`fmu-pack --markdown ID`).
pub const SYMBOL_MARKDOWN: &str = "fmu_glue_markdown";

/// Exports the 34 FMI 2.0 Co-Simulation functions (and the three packing helpers)
/// for model type `$model` from the calling cdylib crate. Use once per crate.
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        const _: () = {
            // libgcc's unwinder linked in whole from the static libgcc_eh.a, so the
            // .so needs nothing outside glibc (std asks for libgcc_s.so.1, which the
            // linker's --as-needed then drops). `-static-libgcc` alone does not do
            // it: std names gcc_s explicitly. Panics still unwind to catch_unwind
            // (tested on the packed binary); the unwinder's symbols stay local.
            #[cfg(all(target_os = "linux", target_env = "gnu"))]
            #[link(name = "gcc_eh", kind = "static", modifiers = "+whole-archive")]
            extern "C" {}

            use ::std::ffi::{c_char, c_int};
            use $crate::entry as e;
            use $crate::types::*;

            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                e::get_types_platform()
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetVersion() -> *const c_char {
                e::get_version()
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                on: fmi2Boolean,
                n: usize,
                cats: *const fmi2String,
            ) -> Status {
                unsafe { e::set_debug_logging::<$model>(c, on, n, cats) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: fmi2String,
                ty: c_int,
                guid: fmi2String,
                resources: fmi2String,
                functions: *const CallbackFunctions,
                visible: fmi2Boolean,
                logging_on: fmi2Boolean,
            ) -> fmi2Component {
                unsafe {
                    e::instantiate::<$model>(
                        name, ty, guid, resources, functions, visible, logging_on,
                    )
                }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                unsafe { e::free_instance::<$model>(c) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: fmi2Component,
                tol_defined: fmi2Boolean,
                tol: fmi2Real,
                start: fmi2Real,
                stop_defined: fmi2Boolean,
                stop: fmi2Real,
            ) -> Status {
                unsafe {
                    e::setup_experiment::<$model>(c, tol_defined, tol, start, stop_defined, stop)
                }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> Status {
                unsafe { e::enter_initialization_mode::<$model>(c) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> Status {
                unsafe { e::exit_initialization_mode::<$model>(c) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> Status {
                unsafe { e::terminate::<$model>(c) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> Status {
                unsafe { e::reset::<$model>(c) }
            }
            $crate::__export_get_set!($model, fmi2GetReal, get_real, *mut fmi2Real);
            $crate::__export_get_set!($model, fmi2GetInteger, get_integer, *mut fmi2Integer);
            $crate::__export_get_set!($model, fmi2GetBoolean, get_boolean, *mut fmi2Boolean);
            $crate::__export_get_set!($model, fmi2GetString, get_string, *mut fmi2String);
            $crate::__export_get_set!($model, fmi2SetReal, set_real, *const fmi2Real);
            $crate::__export_get_set!($model, fmi2SetInteger, set_integer, *const fmi2Integer);
            $crate::__export_get_set!($model, fmi2SetBoolean, set_boolean, *const fmi2Boolean);
            $crate::__export_get_set!($model, fmi2SetString, set_string, *const fmi2String);
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> Status {
                unsafe { e::get_fmu_state::<$model>(c, s) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, s: fmi2FMUstate) -> Status {
                unsafe { e::set_fmu_state::<$model>(c, s) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> Status {
                unsafe { e::free_fmu_state::<$model>(c, s) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                s: fmi2FMUstate,
                size: *mut usize,
            ) -> Status {
                unsafe { e::serialized_fmu_state_size::<$model>(c, s, size) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
                bytes: *mut fmi2Byte,
                size: usize,
            ) -> Status {
                unsafe { e::serialize_fmu_state::<$model>(c, s, bytes, size) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                bytes: *const fmi2Byte,
                size: usize,
                s: *mut fmi2FMUstate,
            ) -> Status {
                unsafe { e::deserialize_fmu_state::<$model>(c, bytes, size, s) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: fmi2Component,
                vu: *const fmi2ValueReference,
                nu: usize,
                vk: *const fmi2ValueReference,
                nk: usize,
                dk: *const fmi2Real,
                du: *mut fmi2Real,
            ) -> Status {
                unsafe { e::get_directional_derivative::<$model>(c, vu, nu, vk, nk, dk, du) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                order: *const fmi2Integer,
                value: *const fmi2Real,
            ) -> Status {
                unsafe { e::set_real_input_derivatives::<$model>(c, vr, nvr, order, value) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                order: *const fmi2Integer,
                value: *mut fmi2Real,
            ) -> Status {
                unsafe { e::get_real_output_derivatives::<$model>(c, vr, nvr, order, value) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: fmi2Component,
                t: fmi2Real,
                h: fmi2Real,
                no_set_prior: fmi2Boolean,
            ) -> Status {
                unsafe { e::do_step::<$model>(c, t, h, no_set_prior) }
            }
            /// # Safety
            /// FMI 2.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> Status {
                unsafe { e::cancel_step::<$model>(c) }
            }
            $crate::__export_status!($model, fmi2GetStatus, get_status, Status);
            $crate::__export_status!($model, fmi2GetRealStatus, get_real_status, fmi2Real);
            $crate::__export_status!(
                $model,
                fmi2GetIntegerStatus,
                get_integer_status,
                fmi2Integer
            );
            $crate::__export_status!(
                $model,
                fmi2GetBooleanStatus,
                get_boolean_status,
                fmi2Boolean
            );
            $crate::__export_status!($model, fmi2GetStringStatus, get_string_status, fmi2String);

            /// Packing helper (not FMI): this binary's `modelDescription.xml`.
            #[no_mangle]
            pub extern "C" fn fmu_glue_model_description() -> *const c_char {
                static TEXT: ::std::sync::OnceLock<Option<::std::ffi::CString>> =
                    ::std::sync::OnceLock::new();
                TEXT.get_or_init(|| {
                    ::std::panic::catch_unwind($crate::xml::model_description::<$model>)
                        .ok()
                        .and_then(|s| ::std::ffi::CString::new(s).ok())
                })
                .as_ref()
                .map_or(::std::ptr::null(), |s| s.as_ptr())
            }
            /// Packing helper (not FMI): the variable table as Markdown.
            #[no_mangle]
            pub extern "C" fn fmu_glue_markdown() -> *const c_char {
                static TEXT: ::std::sync::OnceLock<Option<::std::ffi::CString>> =
                    ::std::sync::OnceLock::new();
                TEXT.get_or_init(|| {
                    ::std::panic::catch_unwind($crate::xml::markdown::<$model>)
                        .ok()
                        .and_then(|s| ::std::ffi::CString::new(s).ok())
                })
                .as_ref()
                .map_or(::std::ptr::null(), |s| s.as_ptr())
            }
            /// Packing helper (not FMI): this binary's `documentation/index.html`.
            #[no_mangle]
            pub extern "C" fn fmu_glue_documentation() -> *const c_char {
                static TEXT: ::std::sync::OnceLock<Option<::std::ffi::CString>> =
                    ::std::sync::OnceLock::new();
                TEXT.get_or_init(|| {
                    ::std::panic::catch_unwind($crate::xml::documentation::<$model>)
                        .ok()
                        .and_then(|s| ::std::ffi::CString::new(s).ok())
                })
                .as_ref()
                .map_or(::std::ptr::null(), |s| s.as_ptr())
            }
        };
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __export_get_set {
    ($model:ty, $sym:ident, $f:ident, $ptr:ty) => {
        /// # Safety
        /// FMI 2.0 contract.
        #[no_mangle]
        pub unsafe extern "C" fn $sym(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: $ptr,
        ) -> Status {
            unsafe { e::$f::<$model>(c, vr, nvr, value) }
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __export_status {
    ($model:ty, $sym:ident, $f:ident, $out:ty) => {
        /// # Safety
        /// FMI 2.0 contract.
        #[no_mangle]
        pub unsafe extern "C" fn $sym(c: fmi2Component, kind: c_int, value: *mut $out) -> Status {
            unsafe { e::$f::<$model>(c, kind, value) }
        }
    };
}
