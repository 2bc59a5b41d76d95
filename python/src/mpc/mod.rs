//! Bindings of the MPC: `Ocp`, `RtiSettings`, `RtiSolver` with `prepare` / `feedback` /
//! `step` / `solve`, and the typed reports, one file per topic as in the Rust crate.

mod ocp;
mod report;
mod settings;
mod solver;

use pyo3::prelude::*;

pub(crate) use ocp::PyOcp;
pub(crate) use report::{PyInitialPlan, PyQpFailure, PyQpForm, PySolverStatus, PySqpStatus, PyStepReport, PyWarmStart};
pub(crate) use report::{PySqpReport, PyTimings};
pub(crate) use settings::{PyClarabelSettings, PyQpSettings, PyRtiSettings};
pub(crate) use solver::{PyRtiSolver, set_references};

/// Registers the classes of this module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySolverStatus>()?;
    m.add_class::<PyQpFailure>()?;
    m.add_class::<PySqpStatus>()?;
    m.add_class::<PyQpForm>()?;
    m.add_class::<PyWarmStart>()?;
    m.add_class::<PyInitialPlan>()?;
    m.add_class::<PyTimings>()?;
    m.add_class::<PyStepReport>()?;
    m.add_class::<PySqpReport>()?;
    m.add_class::<PyClarabelSettings>()?;
    m.add_class::<PyQpSettings>()?;
    m.add_class::<PyRtiSettings>()?;
    m.add_class::<PyOcp>()?;
    m.add_class::<PyRtiSolver>()?;
    Ok(())
}
