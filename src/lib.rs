//! # metampc
//!
//! Fast online adaptive neural model predictive control via meta-learning: a nominal physics model
//! plus a small neural network that learns the residual dynamics online, its initial weights
//! meta-learned (MAML) so that a few gradient steps on a few samples adapt it to a new system.
//!
//! This facade re-exports the member crates; most users want the [`prelude`].
//!
//! ```
//! use metampc::prelude::*;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // The paper's cart-pole problem over the nominal model plus a residual network.
//! let ocp = Ocp::builder(4, 1)
//!     .horizon(20)
//!     .dt(0.05)
//!     .state_weight_diag(&[5.0, 0.1, 5.0, 0.1])
//!     .input_weight_diag(&[0.1])
//!     .input_bounds(&[-10.0], &[10.0])
//!     .build()?;
//! let nominal = CartPole::new(CartPoleParams::nominal())?;
//! let mlp = Mlp::new(&[5, 64, 64, 64, 2], Activation::Relu, 7)?;
//! let mut controller = AdaptiveController::new(Variant::Mlp, ocp, nominal, mlp, ControllerSettings::default())?;
//! let mut plant = RapierCartPole::new(CartPoleConfig::default(), PlantSettings::default())?;
//! let (mut x, mut u) = (vec![0.5, 0.0, 0.1, 0.0], vec![0.0]);
//! plant.reset(&x)?;
//! controller.start_episode(&x, &u)?;
//! for _ in 0..50 {
//!     let report = controller.step(&x, &mut u)?; // RTI step, then label and (when due) adapt
//!     assert!(report.mpc.status.is_solved());
//!     plant.step(&u)?;
//!     plant.measure(&mut x)?;
//! }
//! # Ok(())
//! # }
//! ```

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
    pub use metampc_adapt::{
        AdaptationEvent, Adapter, AdapterConfig, AdaptiveController, ControllerSettings, LabelPairing, UpdateMode,
        UpdateOutcome, UpdateSchedule, Variant,
    };
    pub use metampc_core::Rng;
    pub use metampc_dynamics::{
        CartPole, CartPoleParams, Dynamics, MechanicalSystem, Quadrotor, QuadrotorParams, ResidualDynamics, Rk4,
        VanDerPol, VanDerPolParams,
    };
    pub use metampc_mpc::{
        Ocp, QpFailure, QpForm, QpSettings, RtiSettings, RtiSolver, SolverStatus, StepReport, WarmStart,
    };
    pub use metampc_nn::{
        Activation, Adam, AdamConfig, Architecture, FineTuner, Loss, Maml, MamlConfig, MamlOrder, Mlp, NnError,
        Optimizer, Samples, Sgd, SgdConfig, SupportQuery, TaskSplit, Workspace,
    };
    pub use metampc_sim::{
        AnalyticPlant, CartPoleConfig, EpisodeStatus, Plant, PlantSettings, RapierCartPole, RapierQuadrotor,
    };
}
