//! Continuous-time dynamics for metampc.
//!
//! - [`Dynamics`]: `xdot = f(x, u)` and its Jacobians, single points and batches, into caller
//!   buffers.
//! - Nominal models of the paper ([`VanDerPol`], [`CartPole`], [`Quadrotor`]) with analytic
//!   Jacobians and every physical parameter settable.
//! - [`ResidualDynamics`]: a nominal model plus an MLP on its acceleration rows (or any rows).
//! - [`CompiledModel`]: a model from CasADi's (or acados') generated C, loaded from a shared
//!   library or compiled from a `.c` file (cached), evaluated natively.
//! - [`Rk4`]: RK4 discretization with exact sensitivities, one or more substeps per interval.
//!
//! Nothing here knows about optimization or control.

pub mod compiled;
mod compiled_types;
mod dynamics;
mod error;
mod models;
mod residual;
mod rk4;

pub use compiled::{CompileSettings, CompiledModel, CompiledModelError, CompiledModelSpec, IntWidth};
pub use dynamics::{Dynamics, MechanicalSystem, batch_size};
pub use error::{DynamicsError, Result};
pub use models::{CartPole, CartPoleParams, GRAVITY, Quadrotor, QuadrotorParams, VanDerPol, VanDerPolParams};
pub use residual::ResidualDynamics;
pub use rk4::Rk4;
