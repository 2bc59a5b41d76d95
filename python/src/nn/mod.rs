//! Bindings of the neural core: `Mlp`, `Loss`, `Adam`, `Sgd`, `Maml`, `Dtype` and their reports,
//! one file per topic as in the Rust crate.

mod dtype;
mod loss;
mod maml;
mod mlp;
mod network;
mod optim;

use pyo3::prelude::*;

pub(crate) use loss::PyLoss;
pub(crate) use maml::{MetaStepReport, PyMaml, PyMamlOrder};
pub(crate) use mlp::{FitReport, PyActivation};
pub(crate) use network::PyMlp;
pub(crate) use optim::{PyAdam, PyAdamConfig, PySgd};

/// Registers the classes of this module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyActivation>()?;
    m.add_class::<dtype::PyDtype>()?;
    m.add_class::<PyMamlOrder>()?;
    m.add_class::<PyLoss>()?;
    m.add_class::<PyMlp>()?;
    m.add_class::<PyAdam>()?;
    m.add_class::<PySgd>()?;
    m.add_class::<PyMaml>()?;
    m.add_class::<FitReport>()?;
    m.add_class::<MetaStepReport>()?;
    Ok(())
}
