//! Nonlinear model predictive control (SPEC §5): settings, the structured QP and
//! the SQP loop.

/// Public for the inner-piece benchmark (`controller/benches/inner.rs`) only.
#[doc(hidden)]
pub mod qp;
mod settings;
mod sqp;

pub use settings::{NmpcSettings, MAX_HORIZON};
pub use sqp::{Nmpc, SolveFailure, SolveInfo};
