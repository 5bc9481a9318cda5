//! The instance state machine of FMI 2.0 Co-Simulation, as a table of the states in
//! which each of the 34 functions may be called. This is the Co-Simulation part of
//! Reference-FMUs' `MASK_fmi2*` table (the Model Exchange states `EventMode` and
//! `ContinuousTimeMode` do not exist in a CS-only FMU and are left out).
//!
//! Transitions (done by `entry`): Instantiate -> Instantiated; EnterInitializationMode
//! -> InitializationMode; ExitInitializationMode -> StepComplete; Terminate ->
//! Terminated; Reset -> Instantiated; any call returning `fmi2Error` because of its
//! arguments or the model -> Terminated (as Reference-FMUs does: only get, reset,
//! free and FMU-state calls remain); a panic -> Fatal (nothing but FreeInstance).
//! A call in a state its mask excludes returns `fmi2Error` and changes nothing.

/// One state of an instance, as a bit so that a set of states is a mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum FmiState {
    StartAndEnd = 1 << 0,
    Instantiated = 1 << 1,
    InitializationMode = 1 << 2,
    StepComplete = 1 << 3,
    StepInProgress = 1 << 4,
    StepFailed = 1 << 5,
    StepCanceled = 1 << 6,
    Terminated = 1 << 7,
    Error = 1 << 8,
    Fatal = 1 << 9,
}

impl FmiState {
    pub const ALL: [FmiState; 10] = [
        FmiState::StartAndEnd,
        FmiState::Instantiated,
        FmiState::InitializationMode,
        FmiState::StepComplete,
        FmiState::StepInProgress,
        FmiState::StepFailed,
        FmiState::StepCanceled,
        FmiState::Terminated,
        FmiState::Error,
        FmiState::Fatal,
    ];

    pub fn bit(self) -> u16 {
        self as u16
    }

    /// Inverse of [`FmiState::bit`] (used when restoring a serialized FMU state).
    pub fn from_bit(bit: u16) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.bit() == bit)
    }
}

use FmiState::*;

const fn mask(states: &[FmiState]) -> u16 {
    let mut m = 0;
    let mut i = 0;
    while i < states.len() {
        m |= states[i] as u16;
        i += 1;
    }
    m
}

const ANY_BUT_FATAL: u16 = mask(&[
    StartAndEnd,
    Instantiated,
    InitializationMode,
    StepComplete,
    StepInProgress,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
]);
const SET_DEBUG_LOGGING: u16 = ANY_BUT_FATAL & !(StartAndEnd as u16);
const FREE_INSTANCE: u16 = mask(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
]);
const GET_VALUES: u16 = mask(&[
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
]);
const SET_VALUES: u16 = mask(&[Instantiated, InitializationMode, StepComplete]);
const GET_STATUS: u16 = mask(&[StepComplete, StepInProgress, StepFailed, Terminated]);

macro_rules! functions {
    ($($variant:ident = $mask:expr,)*) => {
        /// The 34 FMI 2.0 Co-Simulation functions.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum Func {
            $($variant,)*
        }

        impl Func {
            pub const ALL: [Func; 34] = [$(Func::$variant,)*];

            /// States in which the call is allowed (a set of [`FmiState`] bits).
            pub fn mask(self) -> u16 {
                match self {
                    $(Func::$variant => $mask,)*
                }
            }

            /// The C name, e.g. `fmi2DoStep`.
            pub fn name(self) -> &'static str {
                match self {
                    $(Func::$variant => concat!("fmi2", stringify!($variant)),)*
                }
            }
        }
    };
}

functions! {
    GetTypesPlatform = ANY_BUT_FATAL,
    GetVersion = ANY_BUT_FATAL,
    SetDebugLogging = SET_DEBUG_LOGGING,
    Instantiate = mask(&[StartAndEnd]),
    FreeInstance = FREE_INSTANCE,
    SetupExperiment = mask(&[Instantiated]),
    EnterInitializationMode = mask(&[Instantiated]),
    ExitInitializationMode = mask(&[InitializationMode]),
    Terminate = mask(&[StepComplete, StepFailed]),
    Reset = FREE_INSTANCE,
    GetReal = GET_VALUES,
    GetInteger = GET_VALUES,
    GetBoolean = GET_VALUES,
    GetString = GET_VALUES,
    SetReal = SET_VALUES,
    SetInteger = SET_VALUES,
    SetBoolean = SET_VALUES,
    SetString = SET_VALUES,
    GetFMUstate = FREE_INSTANCE,
    SetFMUstate = FREE_INSTANCE,
    FreeFMUstate = FREE_INSTANCE,
    SerializedFMUstateSize = FREE_INSTANCE,
    SerializeFMUstate = FREE_INSTANCE,
    DeSerializeFMUstate = FREE_INSTANCE,
    GetDirectionalDerivative = GET_VALUES,
    SetRealInputDerivatives = SET_VALUES,
    GetRealOutputDerivatives = mask(&[StepComplete, StepFailed, StepCanceled, Terminated, Error]),
    DoStep = mask(&[StepComplete]),
    CancelStep = mask(&[StepInProgress]),
    GetStatus = GET_STATUS,
    GetRealStatus = GET_STATUS,
    GetIntegerStatus = GET_STATUS,
    GetBooleanStatus = GET_STATUS,
    GetStringStatus = GET_STATUS,
}

impl Func {
    pub fn allowed_in(self, state: FmiState) -> bool {
        self.mask() & state.bit() != 0
    }
}

/// The states this glue ever puts an instance in: `entry`'s transitions
/// (Instantiated, InitializationMode, StepComplete, Terminated) and `guarded`'s
/// error (Terminated) and panic (Fatal). `fmi2DoStep` is synchronous and an error
/// terminates, so StepInProgress, StepFailed, StepCanceled and Error never occur.
pub const ENTERED: [FmiState; 5] = [
    Instantiated,
    InitializationMode,
    StepComplete,
    Terminated,
    Fatal,
];

impl FmiState {
    /// Whether a saved FMU state can hold `self`: a state this glue enters and in
    /// which `fmi2GetFMUstate` is allowed. Restoring any other would put the
    /// instance where the glue never goes (and whose masks it was not written for).
    pub fn can_be_saved(self) -> bool {
        ENTERED.contains(&self) && Func::GetFMUstate.allowed_in(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every function x every state, transcribed from the FMI 2.0.4 standard's CS
    /// state machine (section 4.2.4) / Reference-FMUs' masks. Columns: StartAndEnd,
    /// Instantiated, InitializationMode, StepComplete, StepInProgress, StepFailed,
    /// StepCanceled, Terminated, Error, Fatal.
    const EXPECTED: &str = "
        fmi2GetTypesPlatform          xxxxxxxxx.
        fmi2GetVersion                xxxxxxxxx.
        fmi2SetDebugLogging           .xxxxxxxx.
        fmi2Instantiate               x.........
        fmi2FreeInstance              .xxx.xxxx.
        fmi2SetupExperiment           .x........
        fmi2EnterInitializationMode   .x........
        fmi2ExitInitializationMode    ..x.......
        fmi2Terminate                 ...x.x....
        fmi2Reset                     .xxx.xxxx.
        fmi2GetReal                   ..xx.xxxx.
        fmi2GetInteger                ..xx.xxxx.
        fmi2GetBoolean                ..xx.xxxx.
        fmi2GetString                 ..xx.xxxx.
        fmi2SetReal                   .xxx......
        fmi2SetInteger                .xxx......
        fmi2SetBoolean                .xxx......
        fmi2SetString                 .xxx......
        fmi2GetFMUstate               .xxx.xxxx.
        fmi2SetFMUstate               .xxx.xxxx.
        fmi2FreeFMUstate              .xxx.xxxx.
        fmi2SerializedFMUstateSize    .xxx.xxxx.
        fmi2SerializeFMUstate         .xxx.xxxx.
        fmi2DeSerializeFMUstate       .xxx.xxxx.
        fmi2GetDirectionalDerivative  ..xx.xxxx.
        fmi2SetRealInputDerivatives   .xxx......
        fmi2GetRealOutputDerivatives  ...x.xxxx.
        fmi2DoStep                    ...x......
        fmi2CancelStep                ....x.....
        fmi2GetStatus                 ...xxx.x..
        fmi2GetRealStatus             ...xxx.x..
        fmi2GetIntegerStatus          ...xxx.x..
        fmi2GetBooleanStatus          ...xxx.x..
        fmi2GetStringStatus           ...xxx.x..
    ";

    #[test]
    fn every_function_in_every_state_matches_the_standard() {
        let rows: Vec<(&str, &str)> = EXPECTED
            .lines()
            .filter_map(|l| {
                let mut it = l.split_whitespace();
                Some((it.next()?, it.next()?))
            })
            .collect();
        assert_eq!(rows.len(), 34);
        for (func, (name, cols)) in Func::ALL.iter().zip(&rows) {
            assert_eq!(func.name(), *name);
            for (state, c) in FmiState::ALL.iter().zip(cols.chars()) {
                assert_eq!(
                    func.allowed_in(*state),
                    c == 'x',
                    "{} in {:?}",
                    func.name(),
                    state
                );
            }
        }
    }

    #[test]
    fn fatal_allows_nothing_and_bits_round_trip() {
        for f in Func::ALL {
            assert!(!f.allowed_in(Fatal), "{}", f.name());
        }
        for s in FmiState::ALL {
            assert_eq!(FmiState::from_bit(s.bit()), Some(s));
        }
        assert_eq!(FmiState::from_bit(3), None);
    }

    /// Guards the header check of a serialized state: exactly the states in which
    /// this glue can have called fmi2GetFMUstate may be restored.
    #[test]
    fn only_states_the_glue_saves_in_can_be_restored() {
        let saved: Vec<FmiState> = FmiState::ALL
            .into_iter()
            .filter(|s| s.can_be_saved())
            .collect();
        assert_eq!(
            saved,
            [Instantiated, InitializationMode, StepComplete, Terminated]
        );
    }
}
