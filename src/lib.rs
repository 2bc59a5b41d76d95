//! # metampc
//!
//! Fast online adaptive neural model predictive control via meta-learning: a nominal physics model
//! plus a small neural network that learns the residual dynamics online, its initial weights
//! meta-learned (MAML) so that a few gradient steps on a few samples adapt it to a new system.
//!
//! This facade re-exports the member crates; most users want the [`prelude`].

pub use metampc_adapt as adapt;
pub use metampc_core as core;
pub use metampc_dynamics as dynamics;
pub use metampc_experiments as experiments;
pub use metampc_mpc as mpc;
pub use metampc_nn as nn;
pub use metampc_record as record;
pub use metampc_sim as sim;

/// The types most programs need.
pub mod prelude {
    pub use metampc_core::Rng;
    pub use metampc_dynamics::{
        CartPole, CartPoleParams, Dynamics, MechanicalSystem, Quadrotor, QuadrotorParams, ResidualDynamics, Rk4,
        VanDerPol, VanDerPolParams,
    };
    pub use metampc_mpc::{Ocp, QpFailure, QpSettings, RtiSettings, RtiSolver, SolverStatus, StepReport, WarmStart};
    pub use metampc_nn::{
        Activation, Adam, AdamConfig, Architecture, FineTuner, Loss, Maml, MamlConfig, MamlOrder, Mlp, NnError,
        Optimizer, Samples, Sgd, SgdConfig, SupportQuery, Workspace,
    };
}
