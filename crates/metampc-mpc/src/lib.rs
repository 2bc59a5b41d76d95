//! Nonlinear model predictive control by real-time iteration.
//!
//! - [`Ocp`]: horizon, shooting step, quadratic tracking cost, input box, optional hard and soft
//!   state boxes, optional user path constraints ([`PathConstraint`]).
//! - [`RtiSolver`]: Gauss-Newton SQP on the multiple-shooting formulation with RK4; split into
//!   `prepare()` / `feedback(x0)` as acados' SQP_RTI, plus `solve(x0)` to convergence. A
//!   box-constrained QP is solved by a Riccati-recursion interior-point method (HPIPM's
//!   algorithm); any other, sparse or condensed ([`QpForm`]), by Clarabel with a fixed sparsity
//!   pattern updated in place, which is also the structured path's fallback.
//!
//! The solver sees the model only through [`metampc_dynamics::Dynamics`]: a nominal model, a
//! nominal model with a learned residual, or any user model.

mod condensed;
mod error;
mod ocp;
mod qp;
mod report;
mod riccati;
mod rti;
mod snapshot;
mod sparse;

pub use error::{MpcError, Result};
pub use ocp::{Ocp, OcpBuilder, PathConstraint, SlackPenalty, SoftStateBox, StateBox, diag};
pub use qp::{ClarabelSettings, QpFailure, QpForm, QpLimit, QpResiduals, QpSettings};
pub use report::{SolverStatus, SqpReport, SqpStatus, StepReport, Timings};
pub use rti::{InitialPlan, RtiSettings, RtiSolver, WarmStart};
pub use snapshot::{QpSnapshot, QpSolution};
