//! Nonlinear model predictive control (SPEC §5): settings, the structured QP and
//! its two solvers, and the SQP loop.

pub mod qp;
pub mod riccati;
mod settings;
mod sqp;

pub use settings::{
    min_horizon_everywhere, NmpcSettings, QpSolverKind, MAX_HORIZON, MIN_HORIZON_ALWAYS,
    MIN_HORIZON_NEVER,
};
pub use sqp::{rollout, Nmpc, PlanBuffers, SolveFailure, SolveInfo};
