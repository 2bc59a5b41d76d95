//! Bindings of the dynamics: the built-in nominal models, models given as Python callables, and
//! residual composition with an `Mlp`.
//!
//! One file per topic: callable.rs, params.rs, dynamics.rs; the model enums here.

use metampc::dynamics::{CartPole, CompiledModel, MechanicalSystem, Quadrotor, ResidualDynamics, VanDerPol};
use pyo3::prelude::*;

mod callable;
mod dynamics;
mod params;

pub(crate) use callable::CallableModel;
pub(crate) use dynamics::{PyDynamics, PyResidualDynamics, nominal_and_network};
pub(crate) use params::{PyCartPoleParams, PyQuadrotorParams};

/// Every model the Python side can build.
#[derive(Clone)]
pub(crate) enum Model {
    VanDerPol(VanDerPol),
    CartPole(CartPole),
    Quadrotor(Quadrotor),
    Callable(CallableModel),
    Compiled(Box<CompiledModel>),
}

/// Runs `$e` on the model inside whichever variant `$self` is.
macro_rules! each {
    ($how:ident $self:expr, $m:ident => $e:expr) => {
        match $self {
            Model::VanDerPol($m) => $e,
            Model::CartPole($m) => $e,
            Model::Quadrotor($m) => $e,
            Model::Callable($m) => $e,
            Model::Compiled($m) => $e,
        }
    };
}

metampc::dynamics::forward_dynamics!(impl[] for Model, each);

impl MechanicalSystem for Model {
    fn velocity_rows(&self) -> &[usize] {
        each!(ref self, m => m.velocity_rows())
    }
}

/// The model a Python-built solver runs on: a nominal model alone, or with a residual network.
/// One type, so that a solver is one `RtiSolver<SolverModel>` whatever it was built from.
#[derive(Clone)]
#[allow(clippy::large_enum_variant)] // One per solver, built once and never moved in a control step.
pub(crate) enum SolverModel {
    Nominal(Model),
    Residual(ResidualDynamics<Model>),
}

impl SolverModel {
    /// The residual model, if there is one.
    pub(crate) fn residual_mut(&mut self) -> Option<&mut ResidualDynamics<Model>> {
        match self {
            SolverModel::Residual(r) => Some(r),
            SolverModel::Nominal(_) => None,
        }
    }
}

/// Runs `$e` on the model inside whichever variant `$self` is.
macro_rules! either {
    ($how:ident $self:expr, $m:ident => $e:expr) => {
        match $self {
            SolverModel::Nominal($m) => $e,
            SolverModel::Residual($m) => $e,
        }
    };
}

metampc::dynamics::forward_dynamics!(impl[] for SolverModel, either);

/// Registers the classes of this module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCartPoleParams>()?;
    m.add_class::<PyQuadrotorParams>()?;
    m.add_class::<PyDynamics>()?;
    m.add_class::<PyResidualDynamics>()?;
    Ok(())
}
