//! The paper's MPC problems and a fine-step RK4 simulator of the true dynamics.

#![allow(dead_code, missing_docs)]

use metampc_dynamics::{CartPole, CartPoleParams, Dynamics, Quadrotor, QuadrotorParams, Rk4};
use metampc_mpc::{Ocp, RtiSettings, RtiSolver};

pub fn cartpole_ocp() -> Ocp {
    Ocp::paper_cartpole().unwrap()
}

pub fn quadrotor_ocp(params: &QuadrotorParams) -> Ocp {
    Ocp::paper_quadrotor(params).unwrap()
}

pub fn cartpole_solver(settings: RtiSettings) -> RtiSolver<CartPole> {
    let mut s = RtiSolver::new(cartpole_ocp(), CartPole::new(CartPoleParams::default()).unwrap(), settings).unwrap();
    s.set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
    s
}

pub fn quadrotor_solver(settings: RtiSettings) -> RtiSolver<Quadrotor> {
    let params = QuadrotorParams::default();
    let mut s = RtiSolver::new(quadrotor_ocp(&params), Quadrotor::new(params).unwrap(), settings).unwrap();
    let hover = params.hover_thrust();
    s.set_constant_reference(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], &[hover, hover]).unwrap();
    s
}

/// The true plant as RK4 at 250 Hz (5 substeps per 20 ms control period), inputs held.
pub struct Simulator<D: Dynamics> {
    pub model: D,
    rk4: Rk4,
    pub x: Vec<f64>,
}

impl<D: Dynamics> Simulator<D> {
    pub fn new(model: D, x0: &[f64]) -> Self {
        let (n, m) = (model.state_dim(), model.input_dim());
        Self { model, rk4: Rk4::new(n, m, 5, 1).unwrap(), x: x0.to_vec() }
    }
    pub fn step(&mut self, u: &[f64], period: f64) {
        let mut next = vec![0.0; self.x.len()];
        self.rk4.step(&mut self.model, &self.x, u, period, &mut next).unwrap();
        self.x = next;
    }
}
