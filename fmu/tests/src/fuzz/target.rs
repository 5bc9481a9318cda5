//! The FMUs under test as the fuzzer sees them: each one's variables by type
//! and causality, read from its model description, and the logger callback
//! that counts its messages.

use crate::Fmu;
use fmi2::types::*;
use std::ffi::{c_char, c_void, CStr};
use std::sync::atomic::{AtomicU64, Ordering};

/// Counts our logger's messages; flags a message not sent as `"%s"`.
#[derive(Default)]
pub(super) struct Sink {
    pub(super) messages: AtomicU64,
    pub(super) bad_format: AtomicU64,
}

unsafe extern "C" fn count(
    env: *mut c_void,
    _name: *const c_char,
    _status: Status,
    _category: *const c_char,
    format: *const c_char,
    _arg: *const c_char,
) {
    // SAFETY: `env` is the `Sink` we registered; `format` a C string or NULL.
    let sink = unsafe { &*(env as *const Sink) };
    sink.messages.fetch_add(1, Ordering::Relaxed);
    if format.is_null() || unsafe { CStr::from_ptr(format) }.to_bytes() != b"%s" {
        sink.bad_format.fetch_add(1, Ordering::Relaxed);
    }
}

pub(super) fn callbacks(sink: &Sink) -> CallbackFunctions {
    crate::callbacks_with(count, sink as *const Sink as *mut c_void)
}

/// One FMU under test and what the fuzzer needs to know of its variables.
pub(super) struct Target {
    pub(super) fmu: &'static Fmu,
    /// Value references by type: Real, Integer, Boolean.
    pub(super) vrs: [Vec<u32>; 3],
    pub(super) real_outputs: Vec<u32>,
    /// Real inputs, with plausible values (the start values: for the controller
    /// the default HOV, which a plan can dock to).
    pub(super) inputs: Vec<(u32, f64)>,
    pub(super) thrust: Vec<u32>,
    pub(super) thrust_max: Option<u32>,
    pub(super) ts: Option<u32>,
    pub(super) n_vars: u32,
}

impl Target {
    pub(super) fn new(fmu: &'static Fmu) -> Self {
        let mut vrs: [Vec<u32>; 3] = Default::default();
        let mut real_outputs = Vec::new();
        let mut inputs = Vec::new();
        let mut n_vars = 0;
        for tag in fmu.model_description.split("<ScalarVariable").skip(1) {
            let Some(vr) = crate::attr(tag, "valueReference").and_then(|v| v.parse().ok()) else {
                continue;
            };
            n_vars = n_vars.max(vr + 1);
            let body = &tag[..tag.find("</ScalarVariable>").unwrap_or(tag.len())];
            let ty = ["<Real", "<Integer", "<Boolean"]
                .iter()
                .position(|t| body.contains(t));
            if let Some(ty) = ty {
                vrs[ty].push(vr);
                match (ty, crate::attr(tag, "causality")) {
                    (0, Some("output")) => real_outputs.push(vr),
                    (0, Some("input")) => {
                        let start = crate::attr(body, "start").and_then(|v| v.parse().ok());
                        inputs.push((vr, start.unwrap_or(0.0)));
                    }
                    _ => {}
                }
            }
        }
        let has = |n: &str| fmu.model_description.contains(&format!("name=\"{n}\""));
        let thrust = if has("thrustMax") {
            (1..=6).map(|i| fmu.vr(&format!("thrust[{i}]"))).collect()
        } else {
            Vec::new()
        };
        Self {
            fmu,
            vrs,
            real_outputs,
            inputs,
            thrust,
            thrust_max: has("thrustMax").then(|| fmu.vr("thrustMax")),
            ts: has("Ts").then(|| fmu.vr("Ts")),
            n_vars,
        }
    }
}
