//! The paper's pipeline, end to end.
//!
//! - [`ocps`]: the paper's optimal control problems.
//! - [`systems`]: the cart-pole and the quadrotor as experiment systems (models, plants, MPC
//!   problems, references, initial states).
//! - [`closed_loop`]: one closed-loop episode of a plant and an adaptive controller, optionally
//!   recorded to MCAP.
//! - [`dataset`]: meta-training data collected as the paper does, in a documented file format.
//! - [`metatrain`]: MAML over a dataset with a progress bar, checkpoints and a cache.
//! - [`vanderpol`] and [`robots`]: the four experiments; [`paper`]: all of them, with the
//!   study's settings and the paper's claims checked; [`report`]: the study's results and the
//!   table beside the paper's numbers; [`stats`]: summary statistics.
//! - [`plants`]: plants from outside the crate (a user's simulator) in the robot experiments.
//! - [`ablation`]: each protocol choice changed alone, on the robot experiments.
//! - [`plan`]: what each experiment needs (its initialization, its settings) and a run of any
//!   experiment by name, for drivers such as sweeps.

pub mod ablation;
mod claims;
pub mod closed_loop;
mod config;
pub mod dataset;
mod error;
pub mod metatrain;
pub mod ocps;
pub mod paper;
pub mod plan;
pub mod plants;
pub mod progress;
pub mod report;
pub mod robots;
pub mod stats;
pub mod systems;
pub mod validate;
pub mod vanderpol;

pub use error::{ExperimentError, Result};
