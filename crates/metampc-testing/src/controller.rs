//! A small adaptive cart-pole controller: a `[5, 16, 16, 2]` network and updates of 5 epochs
//! on batches of 10 from a buffer of 50, over the nominal cart-pole and [`cartpole_ocp`].

use metampc_adapt::{AdapterConfig, AdaptiveController, ControllerSettings, UpdateMode, UpdateSchedule, Variant};
use metampc_dynamics::{CartPole, CartPoleParams};
use metampc_nn::{Activation, Mlp};

use crate::problems::cartpole_ocp;

/// Updates of 5 epochs on batches of 10 from a buffer of 50, on `schedule`, run as `mode`.
pub fn small_adapter(schedule: UpdateSchedule, mode: UpdateMode) -> AdapterConfig {
    AdapterConfig { schedule, epochs: 5, batch_size: 10, buffer_capacity: 50, mode, ..AdapterConfig::default() }
}

/// A `[5, 16, 16, 2]` ReLU network, seed 3.
pub fn small_mlp() -> Mlp {
    Mlp::new(&[5, 16, 16, 2], Activation::Relu, 3).unwrap()
}

/// The cart-pole with its nominal parameters.
pub fn nominal_cartpole() -> CartPole {
    CartPole::new(CartPoleParams::nominal()).unwrap()
}

/// The MLP variant over [`nominal_cartpole`], [`small_mlp`] and [`cartpole_ocp`].
pub fn cartpole_controller(settings: ControllerSettings) -> AdaptiveController<CartPole> {
    AdaptiveController::new(Variant::Mlp, cartpole_ocp(), nominal_cartpole(), small_mlp(), settings).unwrap()
}
