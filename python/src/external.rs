//! Plants backed by Python objects (a user's simulator): conversion only. The bookkeeping
//! (saturation, seeded noise, episode box, non-finite states) is `metampc::sim::ExternalPlant`'s.
//!
//! The object follows the protocol of `metampc.plants.SimulatorPlant`: a float attribute
//! `control_period`, `reset(x0)`, `step(u)` (hold `u` for one control period) and `measure()`
//! (the true state, in the controller's coordinates). Every call takes the GIL; what
//! `measure()` returns must be a 1-D float array of the state dimension (else a typed shape
//! error), NaN in it ends the episode (`EpisodeStatus.NON_FINITE`), and an exception becomes a
//! `SimError::Simulator` naming the call, carrying the exception and its traceback.
//!
//! A factory is a Python callable called with keyword arguments `seed`, `system`,
//! `experiment`, `control_period`, `substeps` and `gravity`, returning such an object.

use std::sync::Arc;

use metampc::experiments::plants::{self, PlantFactory, PlantRequest};
use metampc::sim::{ExternalPlant, Plant, PlantSettings, SimError, Simulator};
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::to_vector;

/// `err` as text: its type, message and traceback.
fn describe(py: Python<'_>, err: &PyErr) -> String {
    let formatted = py.import("traceback").and_then(|tb| {
        let lines = tb.call_method1("format_exception", (err.get_type(py), err.value(py), err.traceback(py)))?;
        let text: String = "".into_pyobject(py)?.call_method1("join", (lines,))?.extract()?;
        Ok(text)
    });
    formatted.unwrap_or_else(|_| err.to_string())
}

fn failed(py: Python<'_>, during: &'static str, err: &PyErr) -> SimError {
    SimError::Simulator { during, message: describe(py, err) }
}

/// A Python object behind [`Simulator`].
pub(crate) struct PySimulator {
    object: Option<Py<PyAny>>,
    period: f64,
    n: usize,
}

impl PySimulator {
    /// `object` with its `control_period`, for `n` states.
    pub(crate) fn new(py: Python<'_>, object: Py<PyAny>, n: usize) -> Result<Self, SimError> {
        let period = object
            .bind(py)
            .getattr("control_period")
            .and_then(|p| p.extract::<f64>())
            .map_err(|e| failed(py, "control_period", &e))?;
        Ok(Self { object: Some(object), period, n })
    }

    fn call(&self, py: Python<'_>, during: &'static str, arg: Option<&[f64]>) -> Result<Py<PyAny>, SimError> {
        let object = self.object.as_ref().expect("the object lives until drop").bind(py);
        let result = match arg {
            Some(v) => object.call_method1(during, (to_vector(py, v.to_vec()),)),
            None => object.call_method0(during),
        };
        result.map(Bound::unbind).map_err(|e| failed(py, during, &e))
    }
}

impl Simulator for PySimulator {
    fn control_period(&self) -> f64 {
        self.period
    }
    fn reset(&mut self, x0: &[f64]) -> Result<(), SimError> {
        Python::attach(|py| self.call(py, "reset", Some(x0)).map(drop))
    }
    fn advance(&mut self, u: &[f64]) -> Result<(), SimError> {
        Python::attach(|py| self.call(py, "step", Some(u)).map(drop))
    }
    fn read_state(&mut self, out: &mut [f64]) -> Result<(), SimError> {
        Python::attach(|py| {
            let value = self.call(py, "measure", None)?;
            let array = py
                .import("numpy")
                .and_then(|np| np.call_method1("asarray", (value, "float64")))
                .and_then(|a| Ok(a.cast_into::<PyArrayDyn<f64>>()?))
                .map_err(|e| failed(py, "measure", &e))?;
            let shape = array.shape().to_vec();
            if shape.len() != 1 {
                return Err(SimError::Simulator {
                    during: "measure",
                    message: format!("expected a state of shape ({},), got shape {shape:?}", self.n),
                });
            }
            if shape[0] != self.n {
                return Err(SimError::from(metampc::core::LengthMismatch {
                    what: "measure()",
                    expected: self.n,
                    actual: shape[0],
                }));
            }
            let readonly =
                array.try_readonly().map_err(|e| SimError::Simulator { during: "measure", message: e.to_string() })?;
            for (o, v) in out.iter_mut().zip(readonly.as_array().iter()) {
                *o = *v;
            }
            Ok(())
        })
    }
}

impl Drop for PySimulator {
    /// Releases the object with the GIL held (a simulator's `__del__` may disconnect it).
    fn drop(&mut self) {
        if let Some(object) = self.object.take() {
            Python::attach(|_| drop(object));
        }
    }
}

/// The plant of `object` for `n` states with actuator limits `[lower, upper]` and `settings`.
pub(crate) fn simulator_plant(
    py: Python<'_>,
    object: Py<PyAny>,
    n: usize,
    lower: Vec<f64>,
    upper: Vec<f64>,
    settings: PlantSettings,
) -> Result<Box<dyn Plant>, SimError> {
    let simulator = PySimulator::new(py, object, n)?;
    Ok(Box::new(ExternalPlant::new(simulator, n, lower, upper, settings)?))
}

/// Where a factory comes from.
enum Source {
    /// A callable given to one run.
    Callable(Py<PyAny>),
    /// `module.function`, imported at the first trial (the registered backends; the import
    /// fails with the reason when the simulator is not installed).
    Module { module: &'static str, function: &'static str, install: &'static str },
}

/// A Python factory behind [`PlantFactory`].
pub(crate) struct PyPlantFactory {
    source: Source,
}

impl PyPlantFactory {
    /// The factory `callable(**request) -> simulator object`.
    pub(crate) fn callable(callable: Py<PyAny>) -> Self {
        Self { source: Source::Callable(callable) }
    }
}

impl PlantFactory for PyPlantFactory {
    fn plant(&self, request: &PlantRequest) -> metampc::experiments::Result<Box<dyn Plant>> {
        Python::attach(|py| {
            let factory = match &self.source {
                Source::Callable(c) => c.bind(py).clone(),
                Source::Module { module, function, install } => {
                    py.import(*module).and_then(|m| m.getattr(*function)).map_err(|e| SimError::Simulator {
                        during: "factory",
                        message: format!("{module}.{function} is not available ({install}): {e}"),
                    })?
                }
            };
            let kwargs = PyDict::new(py);
            let filled = (|| -> PyResult<()> {
                kwargs.set_item("seed", request.seed)?;
                kwargs.set_item("system", request.system)?;
                kwargs.set_item("experiment", request.experiment)?;
                kwargs.set_item("control_period", request.settings.control_period())?;
                kwargs.set_item("substeps", request.settings.substeps)?;
                kwargs.set_item("gravity", request.gravity)?;
                Ok(())
            })();
            filled.map_err(|e| failed(py, "factory", &e))?;
            let object = factory.call((), Some(&kwargs)).map_err(|e| failed(py, "factory", &e))?;
            let plant = simulator_plant(
                py,
                object.unbind(),
                request.state_dim,
                request.input_lower.clone(),
                request.input_upper.clone(),
                request.settings.clone(),
            )?;
            Ok(plant)
        })
    }
}

/// Registers the Python plant backends of the experiments (`"pybullet"`).
pub(crate) fn register_backends() -> PyResult<()> {
    let pybullet = PyPlantFactory {
        source: Source::Module {
            module: "metampc.plants.pybullet",
            function: "paper_plant",
            install: "pip install metampc[sim]",
        },
    };
    plants::register_backend("pybullet", Arc::new(pybullet)).map_err(crate::errors::experiment_error)
}
