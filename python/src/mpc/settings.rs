//! `QpSettings` and `RtiSettings`.

use metampc::mpc::{QpSettings, RtiSettings};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::report::{PyInitialPlan, PyQpForm, PyWarmStart};
use crate::convert::py_bool;
use crate::errors::mpc_error;

/// Settings of the QP of a control step, on every QP form (the Riccati path and Clarabel's).
/// Unset arguments take the real-time defaults
/// (`QpSettings.real_time()`); `QpSettings.accurate()` are those of the offline SQP. A value,
/// as every settings class: its fields are read-only, and `replace(**changes)` returns a
/// checked copy with some of them changed.
///
/// Arguments:
///     tolerance: Feasibility and duality-gap tolerance (absolute and relative), > 0. Default
///         1e-5.
///     max_iterations: Interior-point iteration limit, >= 1. Default 50.
///     iterative_refinement: Refine the KKT solves (more accurate, slower). Default False.
///     time_limit: Time limit of one solve (s), > 0, `inf` for none, on every form and across
///         the Riccati path's hand-off to Clarabel. Default `inf`.
///     equilibrate: Ruiz equilibration of Clarabel's forms (the Riccati path does not scale).
///         Default False: Clarabel keeps the first QP's scaling across the in-place updates,
///         where it goes stale. Fixed once a solver is built.
///
/// Raises:
///     ConfigurationError: If a setting is out of its range.
#[pyclass(module = "metampc._metampc", name = "QpSettings", frozen, from_py_object)]
#[derive(Clone, Copy)]
pub struct PyQpSettings {
    pub(crate) inner: QpSettings,
}

#[pymethods]
impl PyQpSettings {
    #[new]
    #[pyo3(signature = (*, tolerance = None, max_iterations = None, iterative_refinement = None, time_limit = None,
        equilibrate = None))]
    fn new(
        #[pyo3(from_py_with = crate::convert::real_or_none)] tolerance: Option<f64>,
        #[pyo3(from_py_with = crate::convert::count32_or_none)] max_iterations: Option<u32>,
        iterative_refinement: Option<bool>,
        #[pyo3(from_py_with = crate::convert::real_or_none)] time_limit: Option<f64>,
        equilibrate: Option<bool>,
    ) -> PyResult<Self> {
        let d = QpSettings::real_time();
        let inner = QpSettings {
            tolerance: tolerance.unwrap_or(d.tolerance),
            max_iterations: max_iterations.unwrap_or(d.max_iterations),
            iterative_refinement: iterative_refinement.unwrap_or(d.iterative_refinement),
            time_limit: time_limit.unwrap_or(d.time_limit),
            equilibrate: equilibrate.unwrap_or(d.equilibrate),
        };
        inner.validate().map_err(mpc_error)?;
        Ok(Self { inner })
    }
    /// The real-time defaults: tolerance 1e-5, no iterative refinement, no equilibration.
    #[staticmethod]
    fn real_time() -> Self {
        Self { inner: QpSettings::real_time() }
    }
    /// The offline defaults, for SQP to convergence: tolerance 1e-10 with iterative refinement.
    #[staticmethod]
    fn accurate() -> Self {
        Self { inner: QpSettings::accurate() }
    }
    /// Feasibility and duality-gap tolerance (absolute and relative).
    #[getter]
    fn tolerance(&self) -> f64 {
        self.inner.tolerance
    }
    /// Interior-point iteration limit.
    #[getter]
    fn max_iterations(&self) -> u32 {
        self.inner.max_iterations
    }
    /// Iterative refinement of the KKT solves (more accurate, slower).
    #[getter]
    fn iterative_refinement(&self) -> bool {
        self.inner.iterative_refinement
    }
    /// Time limit of one solve in seconds (`inf` for none).
    #[getter]
    fn time_limit(&self) -> f64 {
        self.inner.time_limit
    }
    /// Ruiz equilibration (off by default: Clarabel keeps the first QP's scaling across the
    /// in-place updates, where it goes stale). Fixed once a solver is built.
    #[getter]
    fn equilibrate(&self) -> bool {
        self.inner.equilibrate
    }
    /// A copy with the fields named in `changes` replaced, checked as the constructor checks.
    ///
    /// Arguments:
    ///     changes: New values by field name, as the constructor's keyword arguments take them.
    ///
    /// Raises:
    ///     TypeError: If a name is not a field.
    ///     ConfigurationError: If a new value is out of its range.
    #[pyo3(signature = (**changes))]
    fn replace<'py>(slf: &Bound<'py, Self>, changes: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyAny>> {
        crate::convert::replaced(
            slf.as_any(),
            &["tolerance", "max_iterations", "iterative_refinement", "time_limit", "equilibrate"],
            changes,
        )
    }
    /// Checks every setting.
    ///
    /// Raises:
    ///     ConfigurationError: If a setting is out of its range.
    fn validate(&self) -> PyResult<()> {
        self.inner.validate().map_err(mpc_error)
    }
    fn __repr__(&self) -> String {
        let q = &self.inner;
        format!(
            "QpSettings(tolerance={:e}, max_iterations={}, iterative_refinement={}, time_limit={}, equilibrate={})",
            q.tolerance,
            q.max_iterations,
            py_bool(q.iterative_refinement),
            q.time_limit,
            py_bool(q.equilibrate)
        )
    }
}

/// Settings of the RTI solver. Unset arguments take the Rust defaults. A value: its fields are
/// read-only, and `replace(**changes)` returns a checked copy with some of them changed.
///
/// Arguments:
///     qp: Settings of the real-time QP of each control step. Default `QpSettings.real_time()`.
///     offline_qp: Settings of the QPs of `RtiSolver.solve`. Default `QpSettings.accurate()`
///         with the equilibration of `qp` (one Clarabel solver serves both).
///     warm_start: How the next linearization point comes from the last plan. Default
///         `WarmStart.SHIFT`.
///     initial_plan: How the first plan of an episode is built. Default `InitialPlan.HOLD`.
///     qp_form: How the QP is posed. Default `QpForm.AUTO`.
///     sqp_tolerance: `solve` stops when the step's infinity norm falls below this, > 0.
///         Default 1e-9.
///     sqp_max_iterations: Iteration limit of `solve`, >= 1. Default 50.
///     step_budget: Compute budget of one control step (s), linearization plus QP, > 0, `inf`
///         for none: the step then stops at its deadline (the fallback plan, or a usable QP
///         iterate) and its report says `out_of_budget`. Not used by `solve`. Default `inf`.
///
/// Raises:
///     ConfigurationError: If a setting is out of its range, or `qp` and `offline_qp` differ in
///         `equilibrate`.
#[pyclass(module = "metampc._metampc", name = "RtiSettings", frozen, from_py_object)]
#[derive(Clone, Copy, Default)]
pub struct PyRtiSettings {
    pub(crate) inner: RtiSettings,
}

#[pymethods]
impl PyRtiSettings {
    #[new]
    #[pyo3(signature = (*, qp = None, offline_qp = None, warm_start = None, initial_plan = None, qp_form = None,
        sqp_tolerance = None, sqp_max_iterations = None, step_budget = None))]
    #[expect(clippy::too_many_arguments, reason = "the keyword arguments of the Python signature")]
    fn new(
        qp: Option<PyQpSettings>,
        offline_qp: Option<PyQpSettings>,
        warm_start: Option<PyWarmStart>,
        initial_plan: Option<PyInitialPlan>,
        qp_form: Option<PyQpForm>,
        #[pyo3(from_py_with = crate::convert::real_or_none)] sqp_tolerance: Option<f64>,
        #[pyo3(from_py_with = crate::convert::count_or_none)] sqp_max_iterations: Option<usize>,
        #[pyo3(from_py_with = crate::convert::real_or_none)] step_budget: Option<f64>,
    ) -> PyResult<Self> {
        let d = RtiSettings::default();
        let mut inner = RtiSettings {
            qp: qp.map_or(d.qp, |q| q.inner),
            offline_qp: offline_qp.map_or(d.offline_qp, |q| q.inner),
            warm_start: warm_start.map_or(d.warm_start, Into::into),
            initial_plan: initial_plan.map_or(d.initial_plan, Into::into),
            qp_form: qp_form.map_or(d.qp_form, Into::into),
            sqp_tolerance: sqp_tolerance.unwrap_or(d.sqp_tolerance),
            sqp_max_iterations: sqp_max_iterations.unwrap_or(d.sqp_max_iterations),
            step_budget: step_budget.unwrap_or(d.step_budget),
        };
        // One Clarabel solver serves both QPs: equilibration set on one applies to both.
        if offline_qp.is_none() {
            inner.offline_qp.equilibrate = inner.qp.equilibrate;
        }
        inner.validate().map_err(mpc_error)?;
        Ok(Self { inner })
    }
    /// Settings of the real-time QPs.
    #[getter]
    fn qp(&self) -> PyQpSettings {
        PyQpSettings { inner: self.inner.qp }
    }
    /// Settings of the QPs of `solve`.
    #[getter]
    fn offline_qp(&self) -> PyQpSettings {
        PyQpSettings { inner: self.inner.offline_qp }
    }
    /// Warm-start policy between control steps.
    #[getter]
    fn warm_start(&self) -> PyWarmStart {
        self.inner.warm_start.into()
    }
    /// How the first plan of an episode is built.
    #[getter]
    fn initial_plan(&self) -> PyInitialPlan {
        self.inner.initial_plan.into()
    }
    /// How the QP is posed.
    #[getter]
    fn qp_form(&self) -> PyQpForm {
        self.inner.qp_form.into()
    }
    /// Step tolerance of `solve`.
    #[getter]
    fn sqp_tolerance(&self) -> f64 {
        self.inner.sqp_tolerance
    }
    /// Iteration limit of `solve`.
    #[getter]
    fn sqp_max_iterations(&self) -> usize {
        self.inner.sqp_max_iterations
    }
    /// Compute budget of one control step (s); `inf` for none.
    #[getter]
    fn step_budget(&self) -> f64 {
        self.inner.step_budget
    }
    /// A copy with the fields named in `changes` replaced, checked as the constructor checks.
    ///
    /// Arguments:
    ///     changes: New values by field name, as the constructor's keyword arguments take them.
    ///
    /// Raises:
    ///     TypeError: If a name is not a field.
    ///     ConfigurationError: If a new value is out of its range.
    #[pyo3(signature = (**changes))]
    fn replace<'py>(slf: &Bound<'py, Self>, changes: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyAny>> {
        crate::convert::replaced(
            slf.as_any(),
            &[
                "qp",
                "offline_qp",
                "warm_start",
                "initial_plan",
                "qp_form",
                "sqp_tolerance",
                "sqp_max_iterations",
                "step_budget",
            ],
            changes,
        )
    }
    /// Checks every setting.
    ///
    /// Raises:
    ///     ConfigurationError: If a setting is out of its range.
    fn validate(&self) -> PyResult<()> {
        self.inner.validate().map_err(mpc_error)
    }
    fn __repr__(&self) -> String {
        format!(
            "RtiSettings(qp={}, offline_qp={}, warm_start=WarmStart.{}, initial_plan=InitialPlan.{}, \
             qp_form=QpForm.{}, sqp_tolerance={:e}, sqp_max_iterations={}, step_budget={})",
            self.qp().__repr__(),
            self.offline_qp().__repr__(),
            PyWarmStart::from(self.inner.warm_start).name(),
            PyInitialPlan::from(self.inner.initial_plan).name(),
            PyQpForm::from(self.inner.qp_form).name(),
            self.inner.sqp_tolerance,
            self.inner.sqp_max_iterations,
            self.inner.step_budget
        )
    }
}
