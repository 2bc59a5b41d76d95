//! A cart-pole and a quadrotor optimal control problem with the paper's weights, horizon and
//! input boxes, and RTI solvers on them with the true model as the nominal one.
//!
//! `metampc_experiments::ocps` holds the paper's problems themselves; its tests check that
//! these are equal to them.

use metampc_dynamics::{CartPole, CartPoleParams, Quadrotor, QuadrotorParams};
use metampc_mpc::{Ocp, OcpBuilder, RtiSettings, RtiSolver};

/// The cart-pole problem's builder: 20 intervals of 0.05 s, `Q = diag(5, 0.1, 5, 0.1)` on every
/// stage and at the end, `R = 0.1`, `|F| <= 10 N`.
pub fn cartpole_ocp_builder() -> OcpBuilder {
    Ocp::builder(4, 1)
        .horizon(20)
        .dt(0.05)
        .state_weight_diag(&[5.0, 0.1, 5.0, 0.1])
        .input_weight_diag(&[0.1])
        .input_bounds(&[-10.0], &[10.0])
}

/// The cart-pole problem of [`cartpole_ocp_builder`].
pub fn cartpole_ocp() -> Ocp {
    cartpole_ocp_builder().build().unwrap()
}

/// The quadrotor problem's builder: 20 intervals of 0.05 s, `Q = diag(5, 0.1, 5, 0.1, 0.1, 0.1)`
/// on every stage and at the end, `R = diag(0.1, 0.1)`, each thrust within the limits of
/// `params`.
pub fn quadrotor_ocp_builder(params: &QuadrotorParams) -> OcpBuilder {
    Ocp::builder(6, 2)
        .horizon(20)
        .dt(0.05)
        .state_weight_diag(&[5.0, 0.1, 5.0, 0.1, 0.1, 0.1])
        .input_weight_diag(&[0.1, 0.1])
        .input_bounds(&[params.thrust_min; 2], &[params.thrust_max; 2])
}

/// The quadrotor problem of [`quadrotor_ocp_builder`].
pub fn quadrotor_ocp(params: &QuadrotorParams) -> Ocp {
    quadrotor_ocp_builder(params).build().unwrap()
}

/// An RTI solver of [`cartpole_ocp`] on the default cart-pole, referenced to the upright rest.
pub fn cartpole_solver(settings: RtiSettings) -> RtiSolver<CartPole> {
    let mut s = RtiSolver::new(cartpole_ocp(), CartPole::new(CartPoleParams::default()).unwrap(), settings).unwrap();
    s.set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
    s
}

/// An RTI solver of [`quadrotor_ocp`] on the default quadrotor, referenced to hover at
/// `[0, 0, 1, 0, 0, 0]`.
pub fn quadrotor_solver(settings: RtiSettings) -> RtiSolver<Quadrotor> {
    let params = QuadrotorParams::default();
    let mut s = RtiSolver::new(quadrotor_ocp(&params), Quadrotor::new(params).unwrap(), settings).unwrap();
    let hover = params.hover_thrust();
    s.set_constant_reference(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], &[hover, hover]).unwrap();
    s
}
