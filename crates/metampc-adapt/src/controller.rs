//! The adaptive MPC: an RTI solver over `nominal + MLP residual`, and an adapter that keeps the
//! residual up to date, in the paper's three variants.
//!
//! Each control step: (1) pick up new weights, if an update finished, by copying them into the
//! solver's residual network (no reallocation, nothing rebuilt); (2) one RTI step from the
//! measured state; (3) label the previous step and, when due, run or start an update. The MPC
//! therefore uses new weights from the control step after the one that produced them (docs/protocol.md,
//! method), in both modes.

use metampc_dynamics::{MechanicalSystem, ResidualDynamics};
use metampc_mpc::{Ocp, RtiSettings, RtiSolver, StepReport};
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

/// What one control step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlReport {
    /// The MPC step.
    pub mpc: StepReport,
    /// The adaptation.
    pub adaptation: AdaptationEvent,
}

/// The adaptive controller (see the module docs).
pub struct AdaptiveController<N: MechanicalSystem + Clone> {
    variant: Variant,
    solver: RtiSolver<ResidualDynamics<N>>,
    adapter: Option<Adapter<N>>,
}

impl<N: MechanicalSystem + Clone + 'static> AdaptiveController<N> {
    /// A controller of `variant` for `ocp` over `nominal`, whose residual network starts from
    /// `mlp` (a fresh initialization for [`Variant::Mlp`], the meta-learned one for
    /// [`Variant::MetaMlp`]; for [`Variant::Nominal`] only its shape matters and the residual is
    /// off). The adapter labels samples over control periods of `control_period` seconds.
    pub fn new(
        variant: Variant,
        ocp: Ocp,
        nominal: N,
        mlp: Mlp,
        adapter: AdapterConfig,
        rti: RtiSettings,
        control_period: f64,
    ) -> Result<Self> {
        let rows = nominal.velocity_rows().to_vec();
        let adapter = match variant {
            Variant::Nominal => None,
            _ => Some(Adapter::new(nominal.clone(), &rows, &mlp, adapter, control_period)?),
        };
        let mut model = ResidualDynamics::on_velocity_rows(nominal, mlp)?;
        model.set_residual_enabled(variant != Variant::Nominal);
        let solver = RtiSolver::new(ocp, model, rti)?;
        Ok(Self { variant, solver, adapter })
    }

    /// The variant.
    pub fn variant(&self) -> Variant {
        self.variant
    }
    /// The RTI solver (its plan, references and settings).
    pub fn solver(&self) -> &RtiSolver<ResidualDynamics<N>> {
        &self.solver
    }
    /// The RTI solver, mutably (to set references or the initial guess).
    pub fn solver_mut(&mut self) -> &mut RtiSolver<ResidualDynamics<N>> {
        &mut self.solver
    }
    /// The adapter (none for the nominal variant).
    pub fn adapter(&self) -> Option<&Adapter<N>> {
        self.adapter.as_ref()
    }
    /// The adapter, mutably.
    pub fn adapter_mut(&mut self) -> Option<&mut Adapter<N>> {
        self.adapter.as_mut()
    }

    /// Starts an episode from `x0`: the plan is initialized by simulating the model with input
    /// `u_guess`, and the adapter forgets its previous sample (weights, optimizer and buffer
    /// persist).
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
    pub fn step(&mut self, x: &[f64], u: &mut [f64]) -> Result<ControlReport> {
        let mut adaptation = AdaptationEvent::default();
        if let Some(adapter) = self.adapter.as_mut() {
            let (finished, weights) = adapter.poll()?;
            if let Some(w) = weights {
                self.solver.dynamics_mut().set_weights(w)?;
                adaptation.weights_arrived = true;
            }
            adaptation.update = finished;
        }
        let mpc = self.solver.step(x, u)?;
        if let Some(adapter) = self.adapter.as_mut() {
            let event = adapter.observe(x, u)?;
            if event.update.is_some() {
                adaptation.update = event.update;
            }
            adaptation.update_started |= event.update_started;
        }
        Ok(ControlReport { mpc, adaptation })
    }
}
