//! The paper's trials: `InitialStateDistribution`, `Trial` and the task families.

use metampc::sim::tasks::{self, InitialStateDistribution, TaskSampling, Trial};
use numpy::PyArray1;
use pyo3::PyClassInitializer;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::field_dict;
use crate::convert::to_vector;
use crate::errors::bad_input;
use crate::models::{PyCartPoleParams, PyQuadrotorParams};

/// A uniform distribution over a box of initial states, with the presets of the paper's
/// experiments. Where `lower == upper` in a component, that component is fixed.
///
/// Arguments:
///     lower: Lower corner, one value per state component.
///     upper: Upper corner, as many values.
///
/// Raises:
///     BadInputError: If the two corners differ in length.
///     ConfigurationError: If a value is not finite or a lower value exceeds its upper.
#[pyclass(module = "metampc._metampc", name = "InitialStateDistribution", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyInitialStateDistribution {
    pub(crate) inner: InitialStateDistribution,
}

#[pymethods]
impl PyInitialStateDistribution {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            ("__new__", "(lower: Sequence[float], upper: Sequence[float]) -> InitialStateDistribution"),
            ("cartpole_stabilization", "() -> InitialStateDistribution"),
            ("quadrotor_stabilization", "() -> InitialStateDistribution"),
            ("quadrotor_tracking", "() -> InitialStateDistribution"),
            ("van_der_pol_training", "() -> InitialStateDistribution"),
            ("van_der_pol_test", "() -> InitialStateDistribution"),
            ("lower", "_F64Array"),
            ("upper", "_F64Array"),
            ("sample", "(seed: int) -> _F64Array"),
        ]
    }
    #[new]
    fn new(
        #[pyo3(from_py_with = crate::convert::reals)] lower: Vec<f64>,
        #[pyo3(from_py_with = crate::convert::reals)] upper: Vec<f64>,
    ) -> PyResult<Self> {
        if lower.len() != upper.len() {
            return Err(bad_input(format!("upper: expected shape ({},), got ({},)", lower.len(), upper.len())));
        }
        if lower.iter().zip(&upper).any(|(l, u)| !(l.is_finite() && u.is_finite() && l <= u)) {
            return Err(crate::errors::config_error("each component needs finite lower <= upper"));
        }
        Ok(Self { inner: InitialStateDistribution { lower, upper } })
    }
    /// Cart-pole stabilization: `p ~ U(-2, 2)`, `th ~ U(-0.2, 0.2)`, both rates `~ U(-0.1, 0.1)`
    /// (docs/protocol.md, "Experiments").
    #[staticmethod]
    fn cartpole_stabilization() -> Self {
        Self { inner: InitialStateDistribution::cartpole_stabilization() }
    }
    /// Quadrotor stabilization: `x ~ U(-1, 1)`, `z ~ U(0.5, 1.5)`, `th ~ U(-0.2, 0.2)`,
    /// velocities `~ U(-0.1, 0.1)` (docs/protocol.md, "Experiments").
    #[staticmethod]
    fn quadrotor_stabilization() -> Self {
        Self { inner: InitialStateDistribution::quadrotor_stabilization() }
    }
    /// Quadrotor circle tracking: near the circle's first point `(0.5, 1)`, positions and angle
    /// within 0.1 of it, velocities `~ U(-0.1, 0.1)` (the paper gives none).
    #[staticmethod]
    fn quadrotor_tracking() -> Self {
        Self { inner: InitialStateDistribution::quadrotor_tracking() }
    }
    /// Van der Pol meta-training episodes: `x0 ~ U(-2, 2)^2`.
    #[staticmethod]
    fn van_der_pol_training() -> Self {
        Self { inner: InitialStateDistribution::van_der_pol_training() }
    }
    /// Van der Pol prediction test: fixed `x0 = [0.5, 0.5]`.
    #[staticmethod]
    fn van_der_pol_test() -> Self {
        Self { inner: InitialStateDistribution::van_der_pol_test() }
    }
    /// Lower corner.
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_vector(py, self.inner.lower.clone())
    }
    /// Upper corner.
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_vector(py, self.inner.upper.clone())
    }
    /// The initial state of trial `seed`, as the experiments draw it.
    ///
    /// Arguments:
    ///     seed: The trial's seed.
    ///
    /// Returns:
    ///     A state, shape `(len(lower),)`.
    ///
    /// Raises:
    ///     TypeError: If `seed` is not an integer (OverflowError if negative).
    fn sample<'py>(
        &self,
        py: Python<'py>,
        #[pyo3(from_py_with = crate::convert::seed)] seed: u64,
    ) -> Bound<'py, PyArray1<f64>> {
        to_vector(py, Trial::new(seed).initial_state(&self.inner))
    }
    fn __hash__(&self) -> u64 {
        crate::value::hash(&self.inner)
    }
    fn __repr__(&self) -> String {
        format!("InitialStateDistribution(lower={:?}, upper={:?})", self.inner.lower, self.inner.upper)
    }
}

/// Everything random about one trial, derived from its seed: its initial state, measurement
/// noise, fresh network and sampled task, each from an independent stream (so changing one
/// setting does not shift another's draws).
///
/// Arguments:
///     seed: The trial's seed (the experiments use 1, 2, ...).
///
/// Raises:
///     TypeError: If `seed` is not an integer (OverflowError if negative).
#[pyclass(module = "metampc._metampc", name = "Trial", frozen, eq, hash, from_py_object)]
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct PyTrial {
    inner: Trial,
}

#[pymethods]
impl PyTrial {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            ("__new__", "(seed: int) -> Trial"),
            ("seed", "int"),
            ("initial_state", "(distribution: InitialStateDistribution) -> _F64Array"),
            ("noise_seed", "int"),
            ("network_seed", "int"),
            ("task_seed", "int"),
        ]
    }
    #[new]
    fn new(#[pyo3(from_py_with = crate::convert::seed)] seed: u64) -> Self {
        Self { inner: Trial::new(seed) }
    }
    /// The trial's seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }
    /// The trial's initial state.
    ///
    /// Arguments:
    ///     distribution: The distribution to draw from.
    ///
    /// Returns:
    ///     A state, shape `(len(distribution.lower),)`.
    ///
    /// Raises:
    ///     TypeError: If `distribution` is not an `InitialStateDistribution`.
    fn initial_state<'py>(
        &self,
        py: Python<'py>,
        distribution: &PyInitialStateDistribution,
    ) -> Bound<'py, PyArray1<f64>> {
        to_vector(py, self.inner.initial_state(&distribution.inner))
    }
    /// Seed of the trial's measurement noise.
    #[getter]
    fn noise_seed(&self) -> u64 {
        self.inner.noise_seed()
    }
    /// Seed of the trial's freshly initialized network.
    #[getter]
    fn network_seed(&self) -> u64 {
        self.inner.network_seed()
    }
    /// Seed of the trial's sampled task.
    #[getter]
    fn task_seed(&self) -> u64 {
        self.inner.task_seed()
    }
    fn __repr__(&self) -> String {
        format!("Trial({})", self.inner.seed)
    }
}

fn sampling(count: Option<usize>, seed: u64) -> TaskSampling {
    match count {
        None => TaskSampling::Grid,
        Some(count) => TaskSampling::Uniform { count, seed },
    }
}

/// Each task's parameters as the keyword dict of its params class `P` (fields `fields`).
fn task_dicts<'py, P, R>(py: Python<'py>, tasks: Vec<R>, fields: &[&str]) -> PyResult<Vec<Bound<'py, PyDict>>>
where
    P: pyo3::PyClass + From<R> + Into<PyClassInitializer<P>>,
{
    tasks.into_iter().map(|task| field_dict(Bound::new(py, P::from(task))?.as_any(), fields)).collect()
}

/// The cart-pole task family: the nominal parameters (the true ones times 0.66) scaled by a
/// ratio in [0.75, 2.0].
///
/// Arguments:
///     count: Number of tasks drawn uniformly; None (the default) gives the paper's grid of 10
///         evenly spaced ratios.
///     seed: Seed of the uniform draws. Default 0.
///
/// Returns:
///     A list of dicts `{"cart_mass", "pole_mass", "half_length", "gravity"}`, keyword
///     arguments for `Dynamics.cartpole` and `Plant.rapier_cartpole`.
///
/// Raises:
///     TypeError: If an argument is not an integer (OverflowError if negative).
#[pyfunction]
#[pyo3(signature = (count = None, seed = 0))]
pub(super) fn cartpole_tasks(
    py: Python<'_>,
    #[pyo3(from_py_with = crate::convert::count_or_none)] count: Option<usize>,
    #[pyo3(from_py_with = crate::convert::seed)] seed: u64,
) -> PyResult<Vec<Bound<'_, PyDict>>> {
    task_dicts::<PyCartPoleParams, _>(py, tasks::cartpole_tasks(sampling(count, seed)), PyCartPoleParams::FIELDS)
}

/// The quadrotor task family: the nominal mass and inertia scaled by ratios in [0.75, 2.0].
///
/// Arguments:
///     count: Number of tasks drawn uniformly; None (the default) gives the paper's 10 x 10 grid
///         of `linspace(0.75, 2.0, 10)` (mass ratio outer, inertia ratio inner).
///     seed: Seed of the uniform draws. Default 0.
///
/// Returns:
///     A list of dicts `{"mass", "inertia", "arm_length", "gravity", "thrust_min",
///     "thrust_max"}`, keyword arguments for `Dynamics.quadrotor` and `Plant.rapier_quadrotor`.
///
/// Raises:
///     TypeError: If an argument is not an integer (OverflowError if negative).
#[pyfunction]
#[pyo3(signature = (count = None, seed = 0))]
pub(super) fn quadrotor_tasks(
    py: Python<'_>,
    #[pyo3(from_py_with = crate::convert::count_or_none)] count: Option<usize>,
    #[pyo3(from_py_with = crate::convert::seed)] seed: u64,
) -> PyResult<Vec<Bound<'_, PyDict>>> {
    task_dicts::<PyQuadrotorParams, _>(py, tasks::quadrotor_tasks(sampling(count, seed)), PyQuadrotorParams::FIELDS)
}

/// The Van der Pol task family.
///
/// Arguments:
///     count: Number of values drawn uniformly in [0, 1]; None (the default) gives the grid
///         `mu in {0.0, 0.1, ..., 1.0}`.
///     seed: Seed of the uniform draws. Default 0.
///
/// Returns:
///     The values of `mu`, for `Dynamics.van_der_pol` and `Plant.van_der_pol`.
///
/// Raises:
///     TypeError: If an argument is not an integer (OverflowError if negative).
#[pyfunction]
#[pyo3(signature = (count = None, seed = 0))]
pub(super) fn van_der_pol_tasks(
    #[pyo3(from_py_with = crate::convert::count_or_none)] count: Option<usize>,
    #[pyo3(from_py_with = crate::convert::seed)] seed: u64,
) -> Vec<f64> {
    tasks::van_der_pol_tasks(sampling(count, seed))
}
