//! Plants integrated from their equations: the analytic twins of the rapier plants and the Van
//! der Pol oscillator.
//!
//! [`AnalyticPlant`] integrates any [`Dynamics`] by RK4 at the physics rate, inputs held over the
//! control period: with the paper's models and the rapier plants' parameters it is their analytic
//! twin (the same system up to the integrator), and with [`metampc_dynamics::VanDerPol`] it is
//! the Van der Pol plant of the paper's first experiment.

use metampc_core::{InvalidSetting, LengthMismatch};
use metampc_dynamics::{CartPole, Dynamics, Quadrotor, Rk4, VanDerPol};

use crate::cartpole::CartPoleConfig;
use crate::error::Result;
use crate::plant::{Plant, PlantCore, PlantSettings, StepOutcome, delegate_core};

/// A plant that integrates `D` by RK4 at the physics rate.
pub struct AnalyticPlant<D: Dynamics> {
    model: D,
    core: PlantCore,
    rk4: Rk4,
    next: Vec<f64>,
}

impl<D: Dynamics> AnalyticPlant<D> {
    /// A plant of `model` with actuator limits `lower`/`upper` (one per input).
    pub fn new(model: D, lower: Vec<f64>, upper: Vec<f64>, settings: PlantSettings) -> Result<Self> {
        let (n, m) = (model.state_dim(), model.input_dim());
        if lower.len() != m || upper.len() != m {
            return Err(crate::SimError::from(LengthMismatch {
                what: "input bounds",
                expected: m,
                actual: lower.len().min(upper.len()),
            }));
        }
        let core = PlantCore::new(settings, n, lower, upper)?;
        Ok(Self { rk4: Rk4::new(n, m, 1, 1)?, next: vec![0.0; n], model, core })
    }
    /// The model.
    pub fn model(&self) -> &D {
        &self.model
    }
}

impl AnalyticPlant<CartPole> {
    /// The analytic twin of [`crate::RapierCartPole`] with `config` (friction must be off: the
    /// paper's model is frictionless).
    pub fn cartpole(config: &CartPoleConfig, settings: PlantSettings) -> Result<Self> {
        config.validate()?;
        if config.cart_friction != 0.0 || config.pole_damping != 0.0 {
            return Err(crate::SimError::from(InvalidSetting::new(
                "friction",
                "the analytic cart-pole is frictionless",
            )));
        }
        let f = config.force_limit;
        Self::new(CartPole::new(config.params)?, vec![-f], vec![f], settings)
    }
}

impl AnalyticPlant<Quadrotor> {
    /// The analytic twin of [`crate::RapierQuadrotor`].
    pub fn quadrotor(params: metampc_dynamics::QuadrotorParams, settings: PlantSettings) -> Result<Self> {
        Self::new(Quadrotor::new(params)?, vec![params.thrust_min; 2], vec![params.thrust_max; 2], settings)
    }
}

impl AnalyticPlant<VanDerPol> {
    /// The Van der Pol oscillator (without input) with damping `mu`.
    pub fn van_der_pol(mu: f64, settings: PlantSettings) -> Result<Self> {
        Self::new(
            VanDerPol::new(metampc_dynamics::VanDerPolParams { mu, with_input: false })?,
            vec![],
            vec![],
            settings,
        )
    }
}

impl<D: Dynamics> Plant for AnalyticPlant<D> {
    fn state_dim(&self) -> usize {
        self.model.state_dim()
    }
    fn input_dim(&self) -> usize {
        self.model.input_dim()
    }
    fn reset(&mut self, x0: &[f64]) -> Result<()> {
        self.core.start(x0)
    }
    fn step(&mut self, u: &[f64]) -> Result<StepOutcome> {
        let saturated = self.core.take_input(u)?;
        let h = self.core.settings.physics_step();
        for _ in 0..self.core.settings.substeps {
            if let Err(e) = self.rk4.step(&mut self.model, &self.core.state, &self.core.input, h, &mut self.next) {
                // A blown-up state ends the episode; anything else is a real error.
                if matches!(e, metampc_dynamics::DynamicsError::NonFinite(_)) {
                    self.core.state.fill(f64::NAN);
                    break;
                }
                return Err(e.into());
            }
            self.core.state.copy_from_slice(&self.next);
        }
        Ok(self.core.finish_step(saturated))
    }
    delegate_core!();
}
