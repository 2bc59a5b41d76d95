//! The nominal cart-pole and quadrotor with a residual network on their velocity rows.

use metampc_dynamics::{CartPole, CartPoleParams, Quadrotor, QuadrotorParams, ResidualDynamics};
use metampc_nn::Mlp;

/// The nominal quadrotor plus `mlp` (`[8, .., 3]`) on its velocity rows.
pub fn residual_quadrotor(mlp: Mlp) -> ResidualDynamics<Quadrotor> {
    ResidualDynamics::on_velocity_rows(Quadrotor::new(QuadrotorParams::nominal()).unwrap(), mlp).unwrap()
}

/// The nominal cart-pole plus `mlp` (`[5, .., 2]`) on its velocity rows.
pub fn residual_cartpole(mlp: Mlp) -> ResidualDynamics<CartPole> {
    ResidualDynamics::on_velocity_rows(CartPole::new(CartPoleParams::nominal()).unwrap(), mlp).unwrap()
}
