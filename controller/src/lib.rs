//! ETQMPC: event-triggered quantized nonlinear MPC for the dynamic docking of an
//! unmanned underwater vehicle (UUV) with a moving manned submersible (HOV),
//! after Ni et al., Symmetry 16(10):1392, 2024.
//!
//! Pure Rust; knows nothing of FMI or MuJoCo. Conventions (SPEC §1): NED world
//! frame, FRD body frame, SI units, headings wrapped to (-pi, pi].

pub mod bsc;
pub mod config;
pub mod docking;
pub mod error;
#[cfg(test)]
mod fault_tests;
pub mod faults;
pub mod feedback;
pub mod frames;
pub mod link;
pub mod local_law;
pub mod metrics;
pub mod model;
pub mod nmpc;
pub mod paper;
pub mod planner;
pub mod quantizer;
pub mod reliability;
pub mod scenario;
pub mod thrusters;
pub mod trigger;

pub use bsc::{Bsc, BscSettings};
pub use error::{ConfigError, Error};
pub use local_law::{FeedForward, LocalLaw, LocalLawSettings};
pub use model::{ModelParams, State, Uuv};
pub use planner::{DockMotion, DockingPlan, PlannerSettings};
pub use quantizer::{Level, Quantizer, QuantizerSettings};
pub use thrusters::{Command, Thrust, ThrusterParams, Thrusters, Wrench};
