//! A structure-exploiting solver for the stage QP of [`crate::nmpc::qp::QpData`]:
//! a primal-dual interior-point method (Mehrotra predictor-corrector) whose
//! Newton systems are solved by a Riccati recursion over the stages, O(N) per
//! iteration, on nalgebra fixed-size matrices, with all memory allocated at
//! construction (optimization-engine's split: `cache` holds the memory, `engine`
//! one step's pieces, `solver` the loop).
//!
//! - Box rows (thrust, velocity) are diagonal in the condensed stage Hessians;
//!   each velocity-box slack is eliminated with its velocity (2x2 per row).
//! - The terminal second-order cone uses Nesterov-Todd scaling; its block
//!   `G' W^-2 G` is a dense 9x9 over `(dx_N, st)`, and eliminating the terminal
//!   slack `st` leaves a dense terminal cost-to-go `P_N`.
//! - Before the interior point, the QP without its inequalities is solved by one
//!   Riccati pass; where that meets every inequality it is the solution.
//! - Within one SQP solve, each QP after the first starts its interior point
//!   from the last one's multipliers and slacks (`solve_warm`; cold where that
//!   falls short of solved), or, with `qp_active_set`, is first solved by an
//!   active-set Newton on the last QP's active set (`active_set`), verified
//!   against the optimality conditions, the interior point where it is not.
//!   The first QP of every solve starts cold, so a solve depends on nothing
//!   but its data (FMU state snapshots stay bit-identical); with
//!   `qp_first_active_set_min_horizon` at or below the horizon it first tries
//!   the Newton on the thrusts its own data (the warm start) holds at a bound,
//!   which keeps that true.
//! - With `qp_active_set`, an interior point whose residuals and relative gap
//!   fall below `CROSSOVER_TOL` (1e-4) hands over once to the Newton, on the set its
//!   iterate suggests and starting from that iterate (the crossover); the
//!   Newton's answer, verified, is the exact solution on that face, and where
//!   it does not verify the interior point goes on from where it was. Its
//!   answer, solved or almost solved, is then polished the same way, on the
//!   set it holds active; where that does not verify it stands as it was.
//! - The Newton holds thrust bounds, velocity-box rows on their bound (with a
//!   zero slack, equalities by a Schur complement on their multipliers:
//!   `equalities`) or beyond it (the slack's quadratic cost), and the cone in
//!   one of its three regimes.
//! - Where the data says its matrices are the last QP's (`QpData::jacobians_kept`,
//!   the SQP's adjoint iterations), a Newton that starts on the last solution's
//!   set with the cone inactive reuses that set's factorisation: bit for bit
//!   what refactoring gives, as the factors are a function of the matrices and
//!   the set alone.
//! - The factorisation's products with `A_k` and `B_k` skip their exact zeros
//!   (heave decoupled, nothing depends on the position: 38 of 64 and 20 of 48)
//!   and give bit for bit the dense products' numbers (`sparse`); each stage is
//!   factored over plain column arrays, in place (`stage`), and the passes'
//!   products with one vector are written over the same arrays (`matvec`), in
//!   nalgebra's order of summation, so that every figure stays bit for bit.
//! - Thrust is scaled by `u_scale` (newtons to O(1)) inside the solver.
//! - Failures (non-finite numbers, a factor that is not positive definite, a
//!   stalled step, the iteration cap, a rate weight) are reported as a status;
//!   the SQP then falls back to Clarabel.

mod active_set;
mod cache;
mod chol6;
mod engine;
mod equalities;
mod matvec;
mod soc;
mod solver;
mod sparse;
mod stage;
mod unconstrained;

pub use solver::RiccatiQp;

use nalgebra::{SMatrix, SVector};

type Mat6 = SMatrix<f64, 6, 6>;
type Mat8 = SMatrix<f64, 8, 8>;
type Mat86 = SMatrix<f64, 8, 6>;
type Mat68 = SMatrix<f64, 6, 8>;
type Mat9 = SMatrix<f64, 9, 9>;
type Vec9 = SVector<f64, 9>;
type Vec12 = SVector<f64, 12>;
