//! ETQMPC: event-triggered quantized nonlinear MPC for the dynamic docking of an
//! unmanned underwater vehicle (UUV) with a moving manned submersible (HOV),
//! after Ni et al., Symmetry 16(10):1392, 2024.
//!
//! Pure Rust; knows nothing of FMI or MuJoCo. Conventions (SPEC §1): NED world
//! frame, FRD body frame, SI units, headings wrapped to (-pi, pi].

pub mod error;
pub mod frames;
pub mod model;
pub mod planner;
pub mod thrusters;

pub use error::{ConfigError, Error};
pub use model::{ModelParams, State, Uuv};
pub use planner::{DockMotion, DockingPlan, PlannerSettings};
pub use thrusters::{Thrust, ThrusterParams, Thrusters, Wrench};
