//! Bindings of the plants (rapier and analytic), their settings, and the task and initial-state
//! distributions of the paper.
//!
//! One file per topic: settings.rs, plant.rs, trials.rs.

use pyo3::prelude::*;

mod plant;
mod settings;
mod trials;

use plant::PyPlant;
use settings::{PyEpisodeStatus, PyPlantSettings, PyStepOutcome};
use trials::{PyInitialStateDistribution, PyTrial, cartpole_tasks, quadrotor_tasks, van_der_pol_tasks};

/// Registers the classes and functions of this module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPlantSettings>()?;
    m.add_class::<PyEpisodeStatus>()?;
    m.add_class::<PyStepOutcome>()?;
    m.add_class::<PyPlant>()?;
    m.add_class::<PyInitialStateDistribution>()?;
    m.add_class::<PyTrial>()?;
    add_functions!(
        m,
        cartpole_tasks: "(count: int | None, seed: int) -> list[dict[str, float]]",
        quadrotor_tasks: "(count: int | None, seed: int) -> list[dict[str, float]]",
        van_der_pol_tasks: "(count: int | None, seed: int) -> list[float]",
    );
    Ok(())
}
