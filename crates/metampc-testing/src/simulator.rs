//! The true plant as RK4 at 250 Hz (5 substeps per 20 ms control period), inputs held.

use metampc_dynamics::{Dynamics, Rk4};

/// A model integrated by fine-step RK4 from a state.
pub struct Simulator<D: Dynamics> {
    /// The true dynamics.
    pub model: D,
    rk4: Rk4,
    /// The current state.
    pub x: Vec<f64>,
}

impl<D: Dynamics> Simulator<D> {
    /// Starts `model` at `x0`.
    pub fn new(model: D, x0: &[f64]) -> Self {
        let (n, m) = (model.state_dim(), model.input_dim());
        Self { model, rk4: Rk4::new(n, m, 5, 1).unwrap(), x: x0.to_vec() }
    }

    /// Advances the state by `period` under the input `u`.
    pub fn step(&mut self, u: &[f64], period: f64) {
        let mut next = vec![0.0; self.x.len()];
        self.rk4.step(&mut self.model, &self.x, u, period, &mut next).unwrap();
        self.x = next;
    }
}
