//! Nonlinear model predictive control (SPEC §5): settings, the structured QP and
//! the SQP loop.

mod qp;
mod settings;
mod sqp;

pub use settings::{NmpcSettings, MAX_HORIZON};
pub use sqp::{Nmpc, PlanBuffers, SolveFailure, SolveInfo};
