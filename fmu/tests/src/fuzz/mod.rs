//! An FMI 2.0 misuse fuzzer (issue #7): random sequences of all 34 `fmi2*` calls
//! with random, often wrong arguments, against both packed FMUs at once, checked
//! against a shadow of the Co-Simulation state machine.
//!
//! Only misuse the standard leaves defined is tried: NULL only where the standard
//! lets the caller pass it (arrays of length 0, `fmi2FreeFMUstate` of a NULL
//! state, a NULL slot for a new FMU state, no categories); never a dangling
//! instance or FMU-state pointer; an FMU state only with the instance that made
//! it, and states are freed before their instance. Everything else is fair game:
//! wrong and out-of-range value references, NaN and infinities, huge, zero and
//! negative step sizes, every call in every state, repeated terminate/reset/free,
//! foreign (the other FMU's), truncated, padded and bit-flipped serialized states.
//!
//! Checked after every call ([`Fuzzer::call`]): never `fmi2Fatal` or
//! `fmi2Pending`; `fmi2Discard` only where the standard has it (DoStep, the status
//! queries); `fmi2Error` for a call its state does not allow, for a value
//! reference of the wrong type or out of range, an invalid step size or
//! communication point, a wrong serialized size, a foreign or damaged blob, an
//! unsupported capability; `fmi2OK` where the call cannot fail. After every
//! successful DoStep all Real outputs are finite and the controller's thrust is
//! within +-thrustMax. The watchdog in [`run`] bounds every sequence in time.

use crate::Fmu;
use fmi2::state::{FmiState, Func};
use fmi2::types::*;
use std::ffi::{c_char, c_int, CStr, CString};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

mod calls;
mod steps;
mod target;
use target::{callbacks, Sink, Target};

/// A small deterministic PRNG (SplitMix64): the same seed gives the same calls.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    pub fn chance(&mut self, p: f64) -> bool {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 <= p
    }
    pub fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.below(xs.len())]
    }
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// What the fuzzer believes an instance is in: FMI state and time. Every state it
/// restores is one it saved (the glue's checksum refuses every bit-flipped blob),
/// so it always knows.
type Shadow = (FmiState, f64);

struct SavedState {
    ptr: fmi2FMUstate,
    shadow: Shadow,
}

struct Inst {
    fmu: usize,
    c: fmi2Component,
    shadow: Shadow,
    states: Vec<SavedState>,
    _sink: Box<Sink>,
}

/// A serialized state in the pool: which FMU made it and what it holds.
struct Blob {
    fmu: usize,
    bytes: Vec<u8>,
    shadow: Shadow,
}

const REALS: [f64; 16] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    3.0,
    1e6,
    -1e6,
    1e300,
    -1e300,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MIN_POSITIVE,
    5e-324,
    f64::MAX,
];
const INTS: [i32; 8] = [0, 1, 2, 3, -1, 5, i32::MAX, i32::MIN];
const STATUS_KINDS: [c_int; 6] = [0, 1, 2, 3, 4, -1];

/// Totals of one run.
#[derive(Debug, Default, Clone)]
pub struct Report {
    pub calls: u64,
    pub sequences: u64,
    /// Returned statuses: Ok, Warning, Discard, Error, Fatal, Pending.
    pub statuses: [u64; 6],
    pub successful_steps: u64,
    pub instances: u64,
    pub log_messages: u64,
    /// Checked calls per function (`Func::ALL` order) and shadow state
    /// (`FmiState::ALL` order).
    pub coverage: Vec<[u64; 10]>,
}

impl Report {
    /// The (function, state) pairs never tried among the functions that go
    /// through the state check and the states a live instance can be in.
    pub fn untried(&self) -> Vec<String> {
        use FmiState::*;
        let states = [Instantiated, InitializationMode, StepComplete, Terminated];
        let mut out = Vec::new();
        for (f, row) in Func::ALL.iter().zip(&self.coverage) {
            if matches!(
                f,
                Func::GetTypesPlatform | Func::GetVersion | Func::Instantiate | Func::FreeInstance
            ) {
                continue;
            }
            for s in states {
                let k = FmiState::ALL.iter().position(|&x| x == s).unwrap_or(0);
                if row[k] == 0 {
                    out.push(format!("{} in {s:?}", f.name()));
                }
            }
        }
        out
    }
}

/// How strictly a call's status is checked beyond the general rules.
#[derive(Clone, Copy, PartialEq)]
enum Must {
    Any,
    Error,
    Ok,
    /// OK or Discard (the status queries for a valid kind).
    OkOrDiscard,
}

pub struct Fuzzer {
    seed: u64,
    rng: Rng,
    targets: Vec<Target>,
    insts: Vec<Inst>,
    blobs: Vec<Blob>,
    pub report: Report,
}

type Res = Result<(), String>;

const MAX_INSTANCES: usize = 6;
const MAX_STATES: usize = 4;
const MAX_BLOBS: usize = 12;

impl Fuzzer {
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            rng: Rng::new(seed),
            targets: vec![Target::new(Fmu::plant()), Target::new(Fmu::controller())],
            insts: Vec::new(),
            blobs: Vec::new(),
            report: Report {
                coverage: vec![[0; 10]; Func::ALL.len()],
                ..Report::default()
            },
        }
    }

    fn api(&self, i: usize) -> &'static crate::Api {
        &self.targets[self.insts[i].fmu].fmu.api
    }

    fn fail(&self, what: String) -> String {
        format!(
            "FMI fuzzer (seed {}, call {}): {what}",
            self.seed, self.report.calls
        )
    }

    /// The general rules for every status, and the shadow's transition on Error.
    /// Returns true if the call was allowed and did not fail.
    fn check(&mut self, i: usize, func: Func, st: Status, must: Must) -> Result<bool, String> {
        self.report.calls += 1;
        self.report.statuses[st as usize] += 1;
        let shadow = self.insts[i].shadow;
        let ctx = || format!("{} in {:?} returned {st:?}", func.name(), shadow);
        if matches!(st, Status::Fatal | Status::Pending) {
            return Err(self.fail(ctx()));
        }
        let may_discard = matches!(
            func,
            Func::DoStep
                | Func::GetStatus
                | Func::GetRealStatus
                | Func::GetIntegerStatus
                | Func::GetBooleanStatus
                | Func::GetStringStatus
        );
        if st == Status::Discard && !may_discard {
            return Err(self.fail(ctx()));
        }
        let (state, time) = shadow;
        let f = Func::ALL.iter().position(|&x| x == func).unwrap_or(0);
        let k = FmiState::ALL.iter().position(|&x| x == state).unwrap_or(0);
        self.report.coverage[f][k] += 1;
        if !func.allowed_in(state) {
            return if st == Status::Error {
                Ok(false)
            } else {
                Err(self.fail(format!("{} (illegal call sequence: Error expected)", ctx())))
            };
        }
        let bad = match must {
            Must::Any => false,
            Must::Error => st != Status::Error,
            Must::Ok => st != Status::Ok,
            Must::OkOrDiscard => !matches!(st, Status::Ok | Status::Discard),
        };
        if bad {
            return Err(self.fail(format!("{} (expected {})", ctx(), must.name())));
        }
        if st == Status::Error {
            // As the glue documents (Reference-FMUs): Error -> Terminated.
            self.insts[i].shadow = (FmiState::Terminated, time);
            return Ok(false);
        }
        Ok(st != Status::Discard)
    }

    /// One random call (or a short helper sequence of checked calls).
    pub fn call(&mut self) -> Res {
        if self.insts.is_empty() || self.rng.chance(0.03) {
            return self.instantiate();
        }
        let i = self.rng.below(self.insts.len());
        if self.rng.chance(0.35) {
            return self.drive(i);
        }
        let f = self.rng.pick(&Func::ALL);
        self.random_call(i, f)
    }

    /// Moves an instance forward the way a correct master would.
    fn drive(&mut self, i: usize) -> Res {
        match self.insts[i].shadow.0 {
            FmiState::Instantiated => {
                let st =
                    unsafe { (self.api(i).setup_experiment)(self.insts[i].c, 0, 0.0, 0.0, 0, 0.0) };
                if self.check(i, Func::SetupExperiment, st, Must::Ok)? {
                    self.insts[i].shadow = (FmiState::Instantiated, 0.0);
                }
                self.random_call(i, Func::EnterInitializationMode)
            }
            FmiState::InitializationMode => self.random_call(i, Func::ExitInitializationMode),
            FmiState::StepComplete if self.rng.chance(0.97) => {
                self.sane_inputs(i)?;
                self.step(i, true)
            }
            _ => self.random_call(i, Func::Reset),
        }
    }

    /// Plausible inputs (start values, jittered), so that stepping can succeed.
    fn sane_inputs(&mut self, i: usize) -> Res {
        let inputs = self.targets[self.insts[i].fmu].inputs.clone();
        let vrs: Vec<u32> = inputs.iter().map(|p| p.0).collect();
        let vals: Vec<f64> = inputs
            .iter()
            .map(|p| p.1 + 0.01 * (self.rng.unit() - 0.5))
            .collect();
        let st = unsafe {
            (self.api(i).set_real)(self.insts[i].c, vrs.as_ptr(), vrs.len(), vals.as_ptr())
        };
        self.check(i, Func::SetReal, st, Must::Any).map(|_| ())
    }

    fn instantiate(&mut self) -> Res {
        if self.insts.len() >= MAX_INSTANCES {
            let i = self.rng.below(self.insts.len());
            return self.free_instance(i);
        }
        let fmu = self.rng.below(2);
        let t = &self.targets[fmu];
        let variant = self.rng.below(6);
        let guid = match variant {
            1 => "{00000000-0000-0000-0000-000000000000}".to_owned(),
            2 => self.targets[1 - fmu].fmu.guid.clone(),
            3 => String::new(),
            _ => t.fmu.guid.clone(),
        };
        let fmu_type = match variant {
            4 => FMI2_MODEL_EXCHANGE,
            5 => self.rng.pick(&[2, -1, 77]),
            _ => FMI2_CO_SIMULATION,
        };
        let name = CString::new(if self.rng.chance(0.1) { "" } else { "fuzz" }).unwrap();
        let good = variant == 0 && !name.as_bytes().is_empty();
        let sink = Box::<Sink>::default();
        let cb = callbacks(&sink);
        let guid = CString::new(guid).unwrap();
        let res = CString::new(if self.rng.chance(0.5) {
            format!("file://{}/resources", t.fmu.dir.display())
        } else {
            "not a uri".to_owned()
        })
        .unwrap();
        let vis = self.rng.pick(&INTS);
        let log = self.rng.pick(&[0, 1, 2]);
        // SAFETY: valid strings and callbacks for the duration of the call.
        let c = unsafe {
            (t.fmu.api.instantiate)(
                name.as_ptr(),
                fmu_type,
                guid.as_ptr(),
                res.as_ptr(),
                &cb,
                vis,
                log,
            )
        };
        self.report.calls += 1;
        if !c.is_null() {
            self.report.instances += 1;
            self.insts.push(Inst {
                fmu,
                c,
                shadow: (FmiState::Instantiated, 0.0),
                states: Vec::new(),
                _sink: sink,
            });
        }
        if good == c.is_null() {
            return Err(self.fail(format!(
                "fmi2Instantiate (variant {variant}, type {fmu_type}) returned {c:?}"
            )));
        }
        Ok(())
    }

    /// Frees the instance's FMU states, then the instance (never twice: it leaves
    /// the table here).
    fn free_instance(&mut self, i: usize) -> Res {
        while let Some(mut s) = self.insts[i].states.pop() {
            let st = unsafe { (self.api(i).free_fmu_state)(self.insts[i].c, &mut s.ptr) };
            if !self.check(i, Func::FreeFMUstate, st, Must::Ok)? || !s.ptr.is_null() {
                return Err(self.fail(format!("fmi2FreeFMUstate failed ({st:?}) before free")));
            }
        }
        let inst = self.insts.swap_remove(i);
        let api = &self.targets[inst.fmu].fmu.api;
        // SAFETY: a live instance, removed from the table: freed exactly once.
        unsafe { (api.free_instance)(inst.c) };
        self.report.calls += 1;
        self.report.log_messages += inst._sink.messages.load(Ordering::Relaxed);
        if inst._sink.bad_format.load(Ordering::Relaxed) > 0 {
            return Err(self.fail("a log message was not sent as \"%s\"".into()));
        }
        Ok(())
    }

    /// Frees everything (the end of a sequence).
    pub fn free_all(&mut self) -> Res {
        while !self.insts.is_empty() {
            self.free_instance(self.insts.len() - 1)?;
        }
        self.blobs.clear();
        Ok(())
    }

    /// Value references of type `ty` (0 Real, 1 Integer, 2 Boolean): mostly valid,
    /// sometimes out of range or of another type. Returns them and whether all
    /// are valid for that type.
    fn vrs(&mut self, fmu: usize, ty: usize) -> (Vec<u32>, bool) {
        let t = &self.targets[fmu];
        let n = self.rng.pick(&[0, 1, 1, 2, 3, 8]);
        let mut out = Vec::with_capacity(n);
        let mut valid = true;
        for _ in 0..n {
            if self.rng.chance(0.15) {
                let bad = match self.rng.below(3) {
                    0 => t.n_vars + self.rng.below(5) as u32,
                    1 => u32::MAX - self.rng.below(2) as u32,
                    _ => {
                        let other = (ty + 1 + self.rng.below(2)) % 3;
                        match t.vrs[other].len() {
                            0 => t.n_vars,
                            k => t.vrs[other][self.rng.below(k)],
                        }
                    }
                };
                valid = false;
                out.push(bad);
            } else if t.vrs[ty].is_empty() {
                valid = false;
                out.push(t.n_vars);
            } else {
                out.push(t.vrs[ty][self.rng.below(t.vrs[ty].len())]);
            }
        }
        (out, valid)
    }

    fn real(&mut self) -> f64 {
        if self.rng.chance(0.5) {
            self.rng.pick(&REALS)
        } else {
            (self.rng.unit() - 0.5) * 20.0
        }
    }

    fn set_state(&mut self, i: usize, s: FmiState) {
        self.insts[i].shadow.0 = s;
    }

    fn own_state(&mut self, i: usize) -> Option<usize> {
        let n = self.insts[i].states.len();
        (n > 0).then(|| self.rng.below(n))
    }

    /// Where a call that makes an FMU state (Get, DeSerialize) puts it: over a
    /// kept state (`Some(k)`, with chance `p`) or in a new one (`None`, the slot
    /// null); `None` overall when the table is full (free a state instead).
    fn state_target(&mut self, i: usize, p: f64) -> Option<(Option<usize>, fmi2FMUstate)> {
        let overwrite = !self.insts[i].states.is_empty() && self.rng.chance(p);
        if !overwrite && self.insts[i].states.len() >= MAX_STATES {
            return None;
        }
        let k = self.rng.below(self.insts[i].states.len().max(1));
        Some(if overwrite {
            (Some(k), self.insts[i].states[k].ptr)
        } else {
            (None, std::ptr::null_mut())
        })
    }

    /// What the standard asks of a call `f` that makes a state into `slot` at
    /// `target` (see [`Self::state_target`]): on OK the state is there (`shadow`
    /// is what restoring it must give), on a refusal no new state was made.
    fn keep_state(
        &mut self,
        i: usize,
        f: Func,
        ok: bool,
        target: Option<usize>,
        slot: fmi2FMUstate,
        shadow: Shadow,
    ) -> Res {
        match target {
            Some(k) if ok => self.insts[i].states[k].shadow = shadow,
            None if ok && slot.is_null() => {
                return Err(self.fail(format!("{} OK but no state", f.name())))
            }
            None if ok => self.insts[i].states.push(SavedState { ptr: slot, shadow }),
            None if !slot.is_null() => {
                return Err(self.fail(format!("{} failed but made a state", f.name())))
            }
            _ => {}
        }
        Ok(())
    }
}

impl Must {
    fn name(self) -> &'static str {
        match self {
            Must::Any => "any",
            Must::Error => "fmi2Error",
            Must::Ok => "fmi2OK",
            Must::OkOrDiscard => "fmi2OK or fmi2Discard",
        }
    }
}

/// Length of the glue's serialized-state header (`fmi2::blob::HEADER_LEN`).
fn fmi2_blob_header() -> usize {
    fmi2::blob::HEADER_LEN
}

/// Runs sequences of `per_sequence` calls from `seed` until `calls` calls were
/// made; every sequence ends with all instances freed. A watchdog aborts the
/// process (printing the seed) if one sequence takes longer than `limit`.
pub fn run(seed: u64, calls: u64, per_sequence: u64, limit: Duration) -> Result<Report, String> {
    let beat = Arc::new(AtomicU64::new(0));
    let done = Arc::new(AtomicU64::new(0));
    let watchdog = {
        let (beat, done) = (beat.clone(), done.clone());
        std::thread::spawn(move || {
            let mut last = (0, Instant::now());
            while done.load(Ordering::Relaxed) == 0 {
                std::thread::sleep(Duration::from_millis(50));
                let b = beat.load(Ordering::Relaxed);
                if b != last.0 {
                    last = (b, Instant::now());
                } else if last.1.elapsed() > limit {
                    eprintln!(
                        "FMI fuzzer (seed {seed}): sequence {b} ran longer than {limit:?}: hang"
                    );
                    std::process::abort();
                }
            }
        })
    };
    let mut fz = Fuzzer::new(seed);
    let result = (|| {
        while fz.report.calls < calls {
            let start = fz.report.calls;
            while fz.report.calls - start < per_sequence {
                fz.call()?;
            }
            fz.free_all()?;
            fz.report.sequences += 1;
            beat.fetch_add(1, Ordering::Relaxed);
        }
        Ok(())
    })();
    done.store(1, Ordering::Relaxed);
    let _ = watchdog.join();
    // After a failure, still free what is left (the failing call's instance too).
    let freed = fz.free_all();
    result.and(freed).map(|_| fz.report)
}
