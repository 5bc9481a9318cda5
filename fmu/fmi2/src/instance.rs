//! One FMU instance (`fmi2Component` points at a boxed [`Instance`]) and the
//! guard every entry point goes through: null and identity check, state check
//! against the [`Func`] mask, `catch_unwind`, error -> Terminated, panic -> Fatal.

use crate::model::{Log, Model};
use crate::state::{FmiState, Func};
use crate::types::{fmi2Component, CallbackFunctions, Status};
use crate::vars::{Access, VarType, Variable};
use std::ffi::{c_char, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

const INSTANCE_MAGIC: u64 = 0x4554_514d_5043_4649; // "ETQMPCFI"

pub struct Instance<M: Model> {
    magic: u64,
    pub(crate) name: CString,
    callbacks: CallbackFunctions,
    pub(crate) log_events: bool,
    pub(crate) log_errors: bool,
    pub(crate) state: FmiState,
    pub(crate) time: f64,
    pub(crate) vars: Vec<Variable<M>>,
    pub(crate) guid: String,
    pub(crate) model: M,
    /// Values were set in Instantiated/InitializationMode since the last
    /// `calculate_initial_unknowns`.
    pub(crate) dirty: bool,
    /// The logged message of the error or panic that stopped the instance
    /// (Terminated or Fatal by an error), repeated in the refusal of every
    /// later call: importers that go on stepping after an `fmi2Error` (ecos
    /// does, logging it only at its debug level) then still show the cause.
    /// Cleared where the state is set anew (`fmi2Reset`, `fmi2SetFMUstate`).
    pub(crate) stopped_by: Option<String>,
}

/// Text to a C string, with interior NULs replaced so nothing is lost silently.
pub(crate) fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', "\\0")).unwrap_or_default()
}

/// Calls the host logger as `logger(env, instanceName, status, category, "%s", msg)`.
pub(crate) fn call_logger(
    callbacks: &CallbackFunctions,
    instance_name: &CString,
    status: Status,
    category: &str,
    msg: &str,
) {
    if let Some(logger) = callbacks.logger {
        let cat = c_string(category);
        let msg = c_string(msg);
        // SAFETY: the host gave us this logger for exactly this call shape; every
        // pointer passed is a valid NUL-terminated string living across the call.
        unsafe {
            logger(
                callbacks.component_environment,
                instance_name.as_ptr(),
                status,
                cat.as_ptr(),
                c"%s".as_ptr(),
                msg.as_ptr() as *const c_char,
            )
        };
    }
}

impl<M: Model> Instance<M> {
    pub(crate) fn new(
        name: CString,
        callbacks: CallbackFunctions,
        logging_on: bool,
        vars: Vec<Variable<M>>,
        guid: String,
    ) -> Self {
        Self {
            magic: INSTANCE_MAGIC,
            name,
            callbacks,
            log_events: logging_on,
            log_errors: true,
            state: FmiState::Instantiated,
            time: 0.0,
            vars,
            guid,
            model: M::new(),
            dirty: true,
            stopped_by: None,
        }
    }

    pub(crate) fn log(&self, status: Status, msg: &str) {
        let (category, on) = if status == Status::Ok {
            ("logEvents", self.log_events)
        } else {
            ("logStatusError", self.log_errors)
        };
        if on {
            call_logger(&self.callbacks, &self.name, status, category, msg);
        }
    }

    /// Forwards a model's messages; returns `fmi2Warning` if it warned.
    pub(crate) fn flush(&self, func: Func, log: Log) -> Status {
        for (status, msg) in &log.messages {
            self.log(*status, &format!("{}: {msg}", func.name()));
        }
        log.worst()
    }

    pub(crate) fn initialized(&self) -> bool {
        !matches!(
            self.state,
            FmiState::Instantiated | FmiState::InitializationMode
        )
    }

    /// Bring InitialUnknowns up to date before a get in InitializationMode.
    pub(crate) fn refresh(&mut self) {
        if self.state == FmiState::InitializationMode && self.dirty {
            self.model.calculate_initial_unknowns();
            self.dirty = false;
        }
    }
}

/// The variable at `vr` if it exists and has type `ty`.
pub(crate) fn lookup<M>(
    vars: &[Variable<M>],
    vr: u32,
    ty: VarType,
) -> Result<&Variable<M>, String> {
    match vars.get(vr as usize) {
        Some(v) if v.var_type() == ty => Ok(v),
        Some(v) => Err(format!(
            "value reference {vr} is `{}`, a {}, not a {}",
            v.name,
            v.var_type().as_str(),
            ty.as_str()
        )),
        None => Err(format!(
            "value reference {vr} is not a {} variable of this model",
            ty.as_str()
        )),
    }
}

/// Reads `vr` into `out` through the table's accessors.
pub(crate) fn get_values<M, T: Copy>(
    vars: &[Variable<M>],
    model: &mut M,
    ty: VarType,
    vrs: &[u32],
    out: &mut [T],
    convert: impl Fn(&Access<M>, &mut M) -> Option<T>,
) -> Result<(), String> {
    for (k, &vr) in vrs.iter().enumerate() {
        let var = lookup(vars, vr, ty)?;
        out[k] = convert(&var.access, model).ok_or("accessor type mismatch")?;
    }
    Ok(())
}

/// Checks every `vr` first (type, settable now), then writes all of them.
pub(crate) fn set_values<M, T: Copy>(
    vars: &[Variable<M>],
    model: &mut M,
    ty: VarType,
    initialized: bool,
    vrs: &[u32],
    values: &[T],
    write: impl Fn(&Access<M>, &mut M, T),
) -> Result<(), String> {
    for &vr in vrs {
        let var = lookup(vars, vr, ty)?;
        if !var.settable(initialized) {
            return Err(format!(
                "`{}` ({}, {}) cannot be set {}",
                var.name,
                var.causality.as_str(),
                var.variability.as_str(),
                if initialized {
                    "after initialization"
                } else {
                    "(it has no start value)"
                }
            ));
        }
    }
    for (&vr, &x) in vrs.iter().zip(values) {
        write(&vars[vr as usize].access, model, x);
    }
    Ok(())
}

/// What the body of an entry point returns: a status for the host, or an error
/// message (logged, fmi2Error, instance -> Terminated).
pub(crate) type Outcome = Result<Status, String>;

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "non-string panic payload".into())
}

/// The instance behind `c`, if `c` is one of ours.
///
/// # Safety
/// `c` must be null or a pointer returned by `fmi2Instantiate` of this model and
/// not yet freed.
pub(crate) unsafe fn instance<'a, M: Model>(c: fmi2Component) -> Option<&'a mut Instance<M>> {
    let p = c as *mut Instance<M>;
    if p.is_null() {
        return None;
    }
    // SAFETY: per the contract above; the magic guards against a stray pointer of
    // the wrong kind in debug-style misuse (not a guarantee).
    let inst = unsafe { &mut *p };
    (inst.magic == INSTANCE_MAGIC).then_some(inst)
}

/// Runs `body` on the instance behind `c` with every check of the entry contract.
///
/// # Safety
/// As [`instance`].
pub(crate) unsafe fn guarded<M: Model>(
    c: fmi2Component,
    func: Func,
    body: impl FnOnce(&mut Instance<M>) -> Outcome,
) -> Status {
    let Some(inst) = (unsafe { instance::<M>(c) }) else {
        return Status::Error;
    };
    if !func.allowed_in(inst.state) {
        let cause = match &inst.stopped_by {
            Some(msg) => format!(", which an earlier error put it in: {msg}"),
            None => String::new(),
        };
        inst.log(
            Status::Error,
            &format!(
                "{}: illegal call sequence: not allowed in state {:?}{cause}",
                func.name(),
                inst.state
            ),
        );
        return Status::Error;
    }
    let raw = inst as *mut Instance<M>;
    // SAFETY: `raw` is the live instance; the closure's borrow ends before we touch
    // it again below.
    match catch_unwind(AssertUnwindSafe(|| body(unsafe { &mut *raw }))) {
        Ok(Ok(status)) => status,
        Ok(Err(msg)) => {
            let inst = unsafe { &mut *raw };
            let msg = format!("{}: {msg}", func.name());
            inst.log(Status::Error, &msg);
            inst.state = FmiState::Terminated;
            inst.stopped_by = Some(msg);
            Status::Error
        }
        Err(payload) => {
            let inst = unsafe { &mut *raw };
            inst.state = FmiState::Fatal;
            let text = panic_text(payload.as_ref());
            let msg = format!("{}: internal error (panic): {text}", func.name());
            // The logger itself could panic only if it is Rust; contain that too.
            let _ = catch_unwind(AssertUnwindSafe(|| inst.log(Status::Fatal, &msg)));
            inst.stopped_by = Some(msg);
            Status::Fatal
        }
    }
}

/// `n` elements at `p`, or an error naming `what` if `n > 0` and `p` is null.
///
/// # Safety
/// If non-null, `p` must point at `n` readable elements.
pub(crate) unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], String> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(format!("{what} is NULL but its length is {n}"));
    }
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(format!("{what} length {n} is impossible"));
    }
    // SAFETY: non-null, length checked against the address space; validity of the
    // host's memory is the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// Mutable counterpart of [`slice`].
///
/// # Safety
/// If non-null, `p` must point at `n` writable elements.
pub(crate) unsafe fn slice_mut<'a, T>(
    p: *mut T,
    n: usize,
    what: &str,
) -> Result<&'a mut [T], String> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(format!("{what} is NULL but its length is {n}"));
    }
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(format!("{what} length {n} is impossible"));
    }
    // SAFETY: as in `slice`.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// Frees an instance.
///
/// # Safety
/// As [`instance`]; `c` is invalid afterwards.
pub(crate) unsafe fn free<M: Model>(c: fmi2Component) {
    if let Some(inst) = unsafe { instance::<M>(c) } {
        inst.magic = 0;
        // SAFETY: created by Box::into_raw in fmi2Instantiate.
        let boxed = unsafe { Box::from_raw(inst as *mut Instance<M>) };
        let _ = catch_unwind(AssertUnwindSafe(move || drop(boxed)));
    }
}
