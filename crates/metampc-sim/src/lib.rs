//! Simulated plants for metampc and the task distributions of meta-learning.
//!
//! - [`Plant`]: zero-order-hold control steps over finer physics substeps, saturation, seeded
//!   measurement noise, episode limits.
//! - [`RapierCartPole`] and [`RapierQuadrotor`] on rapier2d-f64 (double precision: the
//!   quadrotor's inertia is 1.4e-5 kg m^2).
//! - [`AnalyticPlant`]: the paper's equations integrated by RK4 at the physics rate (the rapier
//!   plants' analytic twins, and the Van der Pol plant).
//! - [`ExternalPlant`]: a user's [`Simulator`] (MuJoCo, PyBullet, ...) behind the same
//!   saturation, noise and episode bookkeeping.
//! - [`tasks`]: parameter families, initial-state distributions and trial seeds of docs/protocol.md (experiments).
//!
//! Plants know nothing about controllers.

mod analytic;
mod cartpole;
mod error;
mod external;
mod plant;
mod quadrotor;
pub mod tasks;

pub use analytic::AnalyticPlant;
pub use cartpole::{CartPoleConfig, RapierCartPole, cartpole_energy};
pub use error::{Result, SimError};
pub use external::{ExternalPlant, Simulator};
pub use plant::{EpisodeStatus, Plant, PlantSettings, StepOutcome};
pub use quadrotor::RapierQuadrotor;
