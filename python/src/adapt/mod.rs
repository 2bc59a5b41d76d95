//! Bindings of online adaptation: `AdapterConfig`, `Adapter`, and `AdaptiveController` in the
//! paper's three variants, one file per topic.

mod adapter;
mod controller;
mod report;
mod settings;

use pyo3::prelude::*;

use crate::nn::PyAdamConfig;
use adapter::PyAdapter;
use controller::{PyAdaptiveController, PyVariant};
use report::{PyAdaptationEvent, PyAdapterStats, PyControlReport, PyModelInUse, PyUpdateOutcome, PyUpdateReport};
use settings::{PyAdapterConfig, PyLabelPairing, PyUpdateMode, PyUpdateSchedule};

/// Registers the classes of this module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyUpdateMode>()?;
    m.add_class::<PyLabelPairing>()?;
    m.add_class::<PyUpdateOutcome>()?;
    m.add_class::<PyVariant>()?;
    m.add_class::<PyUpdateSchedule>()?;
    m.add_class::<PyAdamConfig>()?;
    m.add_class::<PyAdapterConfig>()?;
    m.add_class::<PyUpdateReport>()?;
    m.add_class::<PyAdaptationEvent>()?;
    m.add_class::<PyAdapterStats>()?;
    m.add_class::<PyAdapter>()?;
    m.add_class::<PyControlReport>()?;
    m.add_class::<PyModelInUse>()?;
    m.add_class::<PyAdaptiveController>()?;
    Ok(())
}
