//! Test doubles shared by the workspace's test suites (a dev-dependency only, never published).
//!
//! - [`problems`]: a cart-pole and a quadrotor optimal control problem of realistic size (the
//!   paper's weights, horizon and input boxes) and RTI solvers on them.
//! - [`simulator`]: the true plant as fine-step RK4, inputs held over a control period.
//! - [`controller`]: a small adaptive cart-pole controller (a 16-unit network, batches of 10).
//! - [`models`]: the nominal cart-pole and quadrotor with a residual network.
//! - [`scratch`]: a per-process scratch directory for files a test writes.
//!
//! The crates below `metampc-experiments` use it from their integration tests (`tests/`); it
//! depends on them, so their unit tests (`#[cfg(test)]` in `src/`) must not: there the crate
//! under test is a second copy whose types are not this crate's.

pub mod controller;
pub mod models;
pub mod problems;
pub mod scratch;
pub mod simulator;

pub use controller::{cartpole_controller, nominal_cartpole, small_adapter, small_mlp};
pub use models::{residual_cartpole, residual_quadrotor};
pub use problems::{
    cartpole_ocp, cartpole_ocp_builder, cartpole_solver, quadrotor_ocp, quadrotor_ocp_builder, quadrotor_solver,
};
pub use scratch::{scratch_dir, scratch_path};
pub use simulator::Simulator;
