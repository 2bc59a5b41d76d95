//! The adaptive MPC: an RTI solver over `nominal + MLP residual`, and an adapter that keeps the
//! residual up to date, in the paper's three variants.
//!
//! Each control step: (1) pick up new weights, if an update finished, by copying them into the
//! solver's residual network (no reallocation, nothing rebuilt); (2) one RTI step from the
//! measured state; (3) label the previous step and, when due, run or start an update. The MPC
//! therefore uses new weights from the control step after the one that produced them (docs/protocol.md,
//! method), in both modes.
//!
//! When the learned model's step falls back, the same step is solved on the nominal model from
//! a plan held at the measured state, and the controller stays on the nominal model until new
//! weights arrive ([`AdaptiveController::set_nominal_fallback`]). A step that fell back because
//! it ran out of time ([`QpFailure::MaxTime`]: its budget, [`RtiSettings::step_budget`], or the
//! QP's time limit) is not retried: it says nothing against the model, and the retry would
//! have no time left.
//!
//! The residual network computes in `T` (`f64` by default, or `f32`): the solver's model and
//! the adapter's trainer both hold it in `T`, and the adapter's weights go to the model without
//! a conversion. The MPC stays `f64` ([`ResidualDynamics`] rounds states to `T` and widens the
//! network's outputs and Jacobians exactly). A state beyond `T`'s range makes the network's
//! output infinite, the learned model's linearization fails, and the step falls back to the
//! nominal model as any failed learned step does.

use std::time::Instant;

use metampc_core::{Deadline, InvalidSetting, Real};
use metampc_dynamics::{MechanicalSystem, ResidualDynamics};
use metampc_mpc::{Ocp, QpFailure, RtiSettings, RtiSolver, SolverStatus, StepReport};
use metampc_nn::Mlp;

use crate::adapter::{AdaptationEvent, Adapter, AdapterConfig};
use crate::error::Result;

/// The three controllers the paper compares.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Variant {
    /// Nominal MPC: no residual, no adaptation.
    Nominal,
    /// Nominal plus a freshly initialized MLP, fine-tuned online.
    Mlp,
    /// Nominal plus the meta-learned MLP, fine-tuned online (the method).
    MetaMlp,
}

impl Variant {
    /// The name used in tables (`"nominal"`, `"mlp"`, `"meta_mlp"`).
    pub fn name(self) -> &'static str {
        match self {
            Variant::Nominal => "nominal",
            Variant::Mlp => "mlp",
            Variant::MetaMlp => "meta_mlp",
        }
    }
    /// All three, in the paper's order.
    pub const ALL: [Variant; 3] = [Variant::Nominal, Variant::Mlp, Variant::MetaMlp];
}

impl std::fmt::Display for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// Which model produced a control step's input.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum ModelInUse {
    /// The nominal model plus the residual network.
    #[default]
    Learned,
    /// The nominal model alone: the nominal variant, or a learned one degraded after its model
    /// failed.
    Nominal,
}

/// What one control step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlReport {
    /// The MPC step that produced the input.
    pub mpc: StepReport,
    /// The adaptation.
    pub adaptation: AdaptationEvent,
    /// The model of that MPC step.
    pub model: ModelInUse,
    /// Why the learned model's step failed, when this step degraded to the nominal model.
    pub learned_failure: Option<QpFailure>,
}

/// Settings of an [`AdaptiveController`]: everything but the problem, the model and the weights.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ControllerSettings {
    /// Online adaptation (ignored by [`Variant::Nominal`], which does not adapt).
    pub adapter: AdapterConfig,
    /// The MPC.
    pub rti: RtiSettings,
    /// Seconds between control steps, over which the adapter's labels are taken: the plant's
    /// control period (the experiments refuse a controller whose period is not their plant's).
    pub control_period: f64,
    /// Degrade to the nominal model when the learned one's step fails (see the module docs; also
    /// [`AdaptiveController::set_nominal_fallback`]).
    pub nominal_fallback: bool,
}

impl Default for ControllerSettings {
    /// The default adapter and MPC at the paper's 50 Hz, with the nominal fallback on.
    fn default() -> Self {
        Self {
            adapter: AdapterConfig::default(),
            rti: RtiSettings::default(),
            control_period: 0.02,
            nominal_fallback: true,
        }
    }
}

impl ControllerSettings {
    /// Checks every setting (the adapter's and the MPC's too).
    pub fn validate(&self) -> Result<()> {
        if !(self.control_period.is_finite() && self.control_period > 0.0) {
            return Err(InvalidSetting::new(
                "control_period",
                format!("{} s: must be positive and finite", self.control_period),
            )
            .into());
        }
        self.adapter.validate()?;
        self.rti.validate()?;
        Ok(())
    }
}

/// The adaptive controller (see the module docs), its residual network computing in `T`.
pub struct AdaptiveController<N: MechanicalSystem + Clone, T: Real = f64> {
    variant: Variant,
    solver: RtiSolver<ResidualDynamics<N, T>>,
    adapter: Option<Adapter<N, T>>,
    /// Degrade to the nominal model when the learned one fails.
    nominal_fallback: bool,
    /// Seconds between control steps.
    control_period: f64,
    /// A learned variant running on the nominal model until new weights arrive.
    degraded: bool,
    /// The failed step's input, the guess of the held plan (allocated once).
    u_guess: Vec<f64>,
}

impl<N: MechanicalSystem + Clone + 'static> AdaptiveController<N> {
    /// A controller of `variant` for `ocp` over `nominal`, whose residual network starts from
    /// `mlp` (a fresh initialization for [`Variant::Mlp`], the meta-learned one for
    /// [`Variant::MetaMlp`]; for [`Variant::Nominal`] only its shape matters and the residual is
    /// off), with `settings` ([`ControllerSettings::default`] for the paper's). An `f64`
    /// network; [`AdaptiveController::new_as`] takes one of either dtype.
    pub fn new(variant: Variant, ocp: Ocp, nominal: N, mlp: Mlp, settings: ControllerSettings) -> Result<Self> {
        Self::new_as(variant, ocp, nominal, mlp, settings)
    }
}

impl<N: MechanicalSystem + Clone + 'static, T: Real> AdaptiveController<N, T> {
    /// [`AdaptiveController::new`] for a network that computes in `T`: the solver's model
    /// evaluates it in `T`, and the adapter fine-tunes it in `T`.
    pub fn new_as(variant: Variant, ocp: Ocp, nominal: N, mlp: Mlp<T>, settings: ControllerSettings) -> Result<Self> {
        settings.validate()?;
        let rows = nominal.velocity_rows().to_vec();
        let adapter = match variant {
            Variant::Nominal => None,
            _ => Some(Adapter::new_as(nominal.clone(), &rows, &mlp, settings.adapter, settings.control_period)?),
        };
        let mut model = ResidualDynamics::on_velocity_rows(nominal, mlp)?;
        model.set_residual_enabled(variant != Variant::Nominal);
        let u_guess = vec![0.0; ocp.input_dim()];
        let solver = RtiSolver::new(ocp, model, settings.rti)?;
        Ok(Self {
            variant,
            solver,
            adapter,
            nominal_fallback: settings.nominal_fallback,
            control_period: settings.control_period,
            degraded: false,
            u_guess,
        })
    }

    /// Seconds between control steps ([`ControllerSettings::control_period`]).
    pub fn control_period(&self) -> f64 {
        self.control_period
    }

    /// Whether a learned variant degrades to the nominal model when its own step fails (see the
    /// module docs; on by default).
    pub fn set_nominal_fallback(&mut self, on: bool) {
        self.nominal_fallback = on;
        if !on && self.degraded {
            self.use_learned();
        }
    }

    /// The model the next step starts with.
    pub fn model_in_use(&self) -> ModelInUse {
        if self.variant == Variant::Nominal || self.degraded { ModelInUse::Nominal } else { ModelInUse::Learned }
    }

    fn use_learned(&mut self) {
        self.degraded = false;
        self.solver.dynamics_mut().set_residual_enabled(true);
    }

    /// The variant.
    pub fn variant(&self) -> Variant {
        self.variant
    }
    /// The RTI solver (its plan, references and settings).
    pub fn solver(&self) -> &RtiSolver<ResidualDynamics<N, T>> {
        &self.solver
    }
    /// The RTI solver, mutably (to set references or the initial guess).
    pub fn solver_mut(&mut self) -> &mut RtiSolver<ResidualDynamics<N, T>> {
        &mut self.solver
    }
    /// The adapter (none for the nominal variant).
    pub fn adapter(&self) -> Option<&Adapter<N, T>> {
        self.adapter.as_ref()
    }
    /// The adapter, mutably.
    pub fn adapter_mut(&mut self) -> Option<&mut Adapter<N, T>> {
        self.adapter.as_mut()
    }

    /// Starts an episode from `x0`: the plan is initialized from `x0` and `u_guess` as
    /// [`RtiSettings::initial_plan`](metampc_mpc::RtiSettings::initial_plan) says, and the
    /// adapter forgets its previous sample (weights, optimizer and buffer persist).
    pub fn start_episode(&mut self, x0: &[f64], u_guess: &[f64]) -> Result<()> {
        self.solver.initialize(x0, u_guess)?;
        if let Some(a) = self.adapter.as_mut() {
            a.start_episode();
        }
        Ok(())
    }

    /// Ends online adaptation: the adapter (and its worker) is dropped and the controller goes on
    /// with the weights it has, the last good ones. What to do after
    /// [`AdaptError::WorkerStopped`](crate::AdaptError::WorkerStopped) to keep controlling.
    pub fn stop_adaptation(&mut self) {
        self.adapter = None;
    }

    /// One control step from the measured state `x`; the input goes to `u`. If the background
    /// worker has died, [`AdaptError::WorkerStopped`](crate::AdaptError::WorkerStopped) before
    /// anything is solved; the model keeps the last good weights (see
    /// [`AdaptiveController::stop_adaptation`]).
    ///
    /// With [`RtiSettings::step_budget`] the budget covers the whole step up to the input:
    /// taking up new weights, the learned model's MPC step and its retry on the nominal model
    /// share one deadline. The adapter's work comes after the input is written and is not in it
    /// (an inline update runs there; in background mode the hand-off is a copy).
    pub fn step(&mut self, x: &[f64], u: &mut [f64]) -> Result<ControlReport> {
        let deadline = Deadline::after(self.solver.settings().step_budget).0;
        let mut adaptation = AdaptationEvent::default();
        if let Some(adapter) = self.adapter.as_mut() {
            let (finished, weights) = adapter.poll()?;
            if let Some(w) = weights {
                self.solver.dynamics_mut().set_weights(w)?;
                adaptation.weights_arrived = true;
                if self.degraded {
                    self.use_learned();
                }
            }
            adaptation.update = finished;
        }
        let mut model = self.model_in_use();
        let mut mpc = self.mpc_step(x, u, deadline)?;
        let mut learned_failure = None;
        // A step that ran out of time (its budget or the QP's time limit) says nothing against
        // the learned model: no retry.
        if let (SolverStatus::Fallback(why), ModelInUse::Learned, true) = (mpc.status, model, self.nominal_fallback)
            && why != QpFailure::MaxTime
        {
            // The learned model's plan failed: the same step on the nominal model, from a plan
            // held at the measured state (the failed plan may hold the blow-up).
            learned_failure = Some(why);
            self.degraded = true;
            model = ModelInUse::Nominal;
            self.solver.dynamics_mut().set_residual_enabled(false);
            self.u_guess.copy_from_slice(u);
            self.solver.hold(x, &self.u_guess)?;
            mpc = self.mpc_step(x, u, deadline)?;
        }
        if let Some(adapter) = self.adapter.as_mut() {
            let event = adapter.observe(x, u)?;
            if event.update.is_some() {
                adaptation.update = event.update;
            }
            adaptation.update_started |= event.update_started;
        }
        Ok(ControlReport { mpc, adaptation, model, learned_failure })
    }

    fn mpc_step(&mut self, x: &[f64], u: &mut [f64], deadline: Option<Instant>) -> Result<StepReport> {
        Ok(match deadline {
            Some(d) => self.solver.step_by(x, u, d)?,
            None => self.solver.step(x, u)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controller_settings_refuse_a_period_that_is_not_positive_and_finite() {
        assert!(ControllerSettings::default().validate().is_ok());
        for period in [0.0, -0.02, f64::NAN, f64::INFINITY] {
            let settings = ControllerSettings { control_period: period, ..ControllerSettings::default() };
            assert!(settings.validate().is_err(), "{period}");
        }
        let adapter = AdapterConfig { batch_size: 0, ..AdapterConfig::default() };
        assert!(ControllerSettings { adapter, ..ControllerSettings::default() }.validate().is_err());
    }
}
