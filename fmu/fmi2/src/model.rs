//! What a model implements ([`Model`]) and what it gets back from the glue ([`Log`]).

use crate::types::Status;
use crate::vars::Variable;

/// `DefaultExperiment` of the model description.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub step_size: f64,
}

/// Static facts about a model that end up in `modelDescription.xml`.
#[derive(Debug, Clone, Copy)]
pub struct ModelInfo {
    /// `modelIdentifier`: the binary is `binaries/linux64/<id>.so`, the archive `<id>.fmu`.
    pub model_identifier: &'static str,
    pub model_name: &'static str,
    pub description: &'static str,
    pub version: &'static str,
    pub default_experiment: DefaultExperiment,
}

/// Messages a model emits during a call. The glue forwards them to the host's
/// logger after the call (errors and warnings always; infos when the host enabled
/// category `logEvents`) and returns `fmi2Warning` if any warning was emitted.
#[derive(Debug, Default)]
pub struct Log {
    pub(crate) messages: Vec<(Status, String)>,
}

impl Log {
    pub fn info(&mut self, msg: impl Into<String>) {
        self.messages.push((Status::Ok, msg.into()));
    }

    pub fn warning(&mut self, msg: impl Into<String>) {
        self.messages.push((Status::Warning, msg.into()));
    }

    pub(crate) fn worst(&self) -> Status {
        self.messages
            .iter()
            .map(|(s, _)| *s)
            .max()
            .unwrap_or(Status::Ok)
    }
}

/// A Co-Simulation model. All its state lives in `Self` (no globals), so any
/// number of instances may run in any threads.
///
/// Error policy: a `Result::Err(message)` becomes `fmi2Error`, the message is logged
/// (name the offending variable, e.g. "parameter `maxSubstep` must be > 0, got 0"),
/// and the instance moves to Terminated. Panics are caught and become `fmi2Fatal`;
/// they are for bugs only.
pub trait Model: Sized + Send + 'static {
    const INFO: ModelInfo;

    /// The variable table; a variable's value reference is its index. Must not
    /// depend on anything but the type (it is rebuilt per instance and hashed into
    /// the GUID together with the start values read from `Self::new()`).
    fn variables() -> Vec<Variable<Self>>;

    /// A fresh instance holding the start values of every variable.
    fn new() -> Self;

    /// Called in InitializationMode before outputs/calculated parameters are read,
    /// after any set (Reference-FMUs' `calculateValues`): bring the values of the
    /// InitialUnknowns up to date. Default: nothing.
    fn calculate_initial_unknowns(&mut self) {}

    /// `fmi2ExitInitializationMode`: validate parameters (naming any bad one in the
    /// error) and set up the run. After it, outputs must hold their values at the
    /// start time.
    fn exit_initialization(&mut self, log: &mut Log) -> Result<(), String>;

    /// `fmi2DoStep(t, h)`: advance from `t` to `t + h` (h > 0, finite, checked by
    /// the glue) with the inputs as set; outputs then hold their values at `t + h`.
    fn do_step(&mut self, t: f64, h: f64, log: &mut Log) -> Result<(), String>;

    /// `fmi2Reset`: back to the state right after instantiation.
    fn reset(&mut self) {
        *self = Self::new();
    }

    /// Everything needed to resume the run bit for bit (see [`crate::blob::to_bytes`]
    /// for a serde helper). The glue adds magic, GUID, length, time and FMI state.
    fn save_state(&self) -> Result<Vec<u8>, String>;

    /// Inverse of [`Model::save_state`]; must reject (not panic on) bad bytes.
    /// The glue's checksum rejects corrupted blobs, not forged ones: check every
    /// restored value that sizes an allocation, indexes or is counted on against
    /// what the instance's parameters allow.
    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String>;
}
