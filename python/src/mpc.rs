//! Bindings of the MPC: `Ocp`, `RtiSettings`, `RtiSolver` with `prepare` / `feedback` /
//! `step` / `solve`, and the typed reports.

// Enum members are named in Python's UPPER_CASE style.
#![allow(non_camel_case_types, clippy::upper_case_acronyms)]

use std::sync::Mutex;

use metampc::dynamics::{Dynamics, QuadrotorParams};
use metampc::mpc::{
    self as mpc, InitialPlan, MpcError, Ocp, PathConstraint, QpFailure, QpForm, QpSettings, RtiSettings, RtiSolver,
    SlackPenalty, SolverStatus, SqpStatus, WarmStart,
};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{matrix, per_stage, to_matrix, to_vector, vector};
use crate::errors::{bad_input, config_error, mpc_error};
use crate::errors::{detach, detach_interruptible};
use crate::models::{PyDynamics, PyResidualDynamics, SolverModel};

mirror_enum! {
    /// Outcome class of a control step (`StepReport.status`).
    ///
    /// Members:
    ///     SOLVED: The QP was solved to tolerance.
    ///     SOLVED_INACCURATE: The QP was solved to reduced accuracy; its step was taken.
    ///     ACCEPTABLE: A limit stopped the QP at an iterate within the acceptable tolerance; its step
    ///         was taken, and `StepReport.failure` names the limit (`MAX_ITERATIONS`, `MAX_TIME`).
    ///     FALLBACK: No usable QP step: the shifted previous plan, inputs clamped to their box, was
    ///         returned; `StepReport.failure` says why.
    "SolverStatus": PySolverStatus {
        /// The QP was solved to tolerance.
        SOLVED,
        /// The QP was solved to reduced accuracy; the step was taken.
        SOLVED_INACCURATE,
        /// A limit stopped the QP at an acceptable iterate; the step was taken.
        ACCEPTABLE,
        /// No usable QP step: the shifted previous plan (inputs clamped) was returned.
        FALLBACK,
    }
}

mirror_enum! {
    /// Why a control step fell back (`StepReport.failure`) or `solve` stopped
    /// (`SqpReport.failure`).
    ///
    /// Members:
    ///     PRIMAL_INFEASIBLE: The linearized constraints have no solution.
    ///     DUAL_INFEASIBLE: The QP is unbounded below.
    ///     MAX_ITERATIONS: The interior-point iteration limit was reached.
    ///     MAX_TIME: The time limit was reached.
    ///     NUMERICAL: Clarabel stopped on a numerical error.
    ///     NOT_POSITIVE_DEFINITE: The structured path's Riccati factorization met a matrix that is not
    ///         numerically positive definite.
    ///     NON_FINITE_STEP: The step contained a NaN or infinity.
    ///     LINEARIZATION_FAILED: The dynamics or constraints could not be linearized (an error or a
    ///         non-finite value along the plan).
    ///     NOT_PREPARED: `feedback` was called without a successful `prepare`.
    "QpFailure": PyQpFailure <=> QpFailure {
        /// The linearized constraints have no solution.
        PRIMAL_INFEASIBLE = PrimalInfeasible,
        /// The QP is unbounded below.
        DUAL_INFEASIBLE = DualInfeasible,
        /// The interior-point iteration limit was reached.
        MAX_ITERATIONS = MaxIterations,
        /// The time limit was reached.
        MAX_TIME = MaxTime,
        /// Clarabel stopped on a numerical error.
        NUMERICAL = Numerical,
        /// The Riccati factorization met a matrix that is not positive definite.
        NOT_POSITIVE_DEFINITE = NotPositiveDefinite,
        /// The step contained a NaN or infinity.
        NON_FINITE_STEP = NonFiniteStep,
        /// The dynamics or constraints could not be linearized.
        LINEARIZATION_FAILED = LinearizationFailed,
        /// `feedback` was called without a successful `prepare`.
        NOT_PREPARED = NotPrepared,
    }
}

mirror_enum! {
    /// Why `RtiSolver.solve` stopped (`SqpReport.status`).
    ///
    /// Members:
    ///     CONVERGED: The step's infinity norm fell below `sqp_tolerance`.
    ///     MAX_ITERATIONS: `sqp_max_iterations` was reached first.
    ///     QP_FAILED: A QP failed; the iterate before it is kept.
    "SqpStatus": PySqpStatus {
        /// The step fell below the tolerance.
        CONVERGED,
        /// The iteration limit was reached first.
        MAX_ITERATIONS,
        /// A QP failed; the iterate before it is kept.
        QP_FAILED,
    }
}

mirror_enum! {
    /// How the QP of a control step is posed (`RtiSettings.qp_form`).
    ///
    /// Members:
    ///     AUTO: RICCATI for problems with input and hard state boxes only, else the Clarabel form
    ///         with the smaller estimated factorization cost, chosen at construction. The default.
    ///     CONDENSED: States eliminated: `N m` variables and a dense Hessian; best for short
    ///         horizons and few inputs.
    ///     SPARSE: States and inputs as variables with a banded KKT system; best for long horizons.
    ///     RICCATI: The sparse QP solved by a Riccati-recursion interior-point method, with Clarabel
    ///         as its fallback; boxes only (a soft box or path constraints raise ConfigurationError).
    "QpForm": PyQpForm <=> QpForm {
        /// The form with the smaller estimated factorization cost.
        AUTO = Auto,
        /// States eliminated: `N m` variables, dense Hessian.
        CONDENSED = Condensed,
        /// States and inputs as variables, banded KKT system.
        SPARSE = Sparse,
        /// The sparse QP by a Riccati interior-point method (boxes only).
        RICCATI = Riccati,
    }
}

mirror_enum! {
    /// How the next linearization point comes from the last solution (`RtiSettings.warm_start`).
    ///
    /// Members:
    ///     SHIFT: Shift the plan by one stage, repeating the last stage (receding horizon). The
    ///         default.
    ///     KEEP: Keep the plan as it is (RTI iterated on a fixed problem).
    "WarmStart": PyWarmStart <=> WarmStart {
        /// Shift by one stage, repeating the last (receding horizon).
        SHIFT = Shift,
        /// Keep the solution as it is (RTI iterated on a fixed problem).
        KEEP = Keep,
    }
}

mirror_enum! {
    /// How the first plan of an episode is built (`RtiSettings.initial_plan`, used by
    /// `RtiSolver.initialize` and `AdaptiveController.start_episode`).
    ///
    /// Members:
    ///     HOLD: The measured state at every stage, the input guess at every input (what acados
    ///         does at creation). A wrong model cannot spoil it. The default.
    ///     ROLLOUT: The model simulated from the measured state under the input guess; right when
    ///         the model is trusted over the horizon. From an unadapted learned model it can start
    ///         the controller in a bad local solution (docs/decisions.md, "The initial plan").
    ///     GUESS: The plan last set by `RtiSolver.set_initial_guess` (zeros at construction),
    ///         whatever the measured state: acados' iterate at creation (the authors' preset).
    "InitialPlan": PyInitialPlan <=> InitialPlan {
        /// The measured state at every stage.
        HOLD = Hold,
        /// The model simulated under the input guess.
        ROLLOUT = Rollout,
        /// The plan of `set_initial_guess`.
        GUESS = Guess,
    }
}

/// Wall-clock times of one control step, in microseconds.
#[pyclass(module = "metampc._metampc", name = "Timings", frozen, get_all, from_py_object)]
#[derive(Clone, Copy)]
pub struct PyTimings {
    /// RK4 with sensitivities along the horizon.
    pub linearization_us: f64,
    /// Condensing or filling the QP blocks.
    pub qp_build_us: f64,
    /// Initial-state terms and the QP solve.
    pub qp_us: f64,
    /// `prepare()` plus `feedback()`.
    pub total_us: f64,
}

#[pymethods]
impl PyTimings {
    /// Rebuilds a pickled or copied report from its fields, in their order (see
    /// `metampc._pickle`).
    #[staticmethod]
    fn _restore(
        #[pyo3(from_py_with = crate::convert::real)] linearization_us: f64,
        #[pyo3(from_py_with = crate::convert::real)] qp_build_us: f64,
        #[pyo3(from_py_with = crate::convert::real)] qp_us: f64,
        #[pyo3(from_py_with = crate::convert::real)] total_us: f64,
    ) -> Self {
        Self { linearization_us, qp_build_us, qp_us, total_us }
    }
    fn __repr__(&self) -> String {
        format!(
            "Timings(linearization_us={:.1}, qp_build_us={:.1}, qp_us={:.1}, total_us={:.1})",
            self.linearization_us, self.qp_build_us, self.qp_us, self.total_us
        )
    }
}

/// What a control step did.
#[pyclass(module = "metampc._metampc", name = "StepReport", frozen, get_all, from_py_object)]
#[derive(Clone, Copy)]
pub struct PyStepReport {
    /// Outcome class.
    pub status: PySolverStatus,
    /// Why the QP failed, for a fallback; the limit that stopped it, for an acceptable step.
    pub failure: Option<PyQpFailure>,
    /// Why the structured (Riccati) path handed the QP to Clarabel, if it did.
    pub structured_failure: Option<PyQpFailure>,
    /// The QP form that gave the step.
    pub qp_form: PyQpForm,
    /// Primal infeasibility of the QP iterate the step took, relative, as the backend that
    /// solved it (`qp_form`) measures it; None for a fallback.
    pub primal_residual: Option<f64>,
    /// Dual infeasibility (stationarity) of that iterate, relative; None for a fallback.
    pub dual_residual: Option<f64>,
    /// Its complementarity: the Riccati path's mean `s lambda` over the cost's scale, or
    /// Clarabel's duality gap (the smaller of its absolute and relative measures); None for a
    /// fallback.
    pub duality_gap: Option<f64>,
    /// Interior-point iterations.
    pub qp_iterations: u32,
    /// Timings.
    pub timings: PyTimings,
    /// Cost of the returned plan.
    pub cost: f64,
    /// Whether the step ran into `RtiSettings.step_budget`: its linearization or QP was stopped
    /// at the deadline, or it ended after it.
    pub out_of_budget: bool,
}

#[pymethods]
impl PyStepReport {
    /// Rebuilds a pickled or copied report from its fields, in their order (see
    /// `metampc._pickle`).
    #[staticmethod]
    #[expect(clippy::too_many_arguments, reason = "the keyword arguments of the Python signature")]
    fn _restore(
        status: PySolverStatus,
        failure: Option<PyQpFailure>,
        structured_failure: Option<PyQpFailure>,
        qp_form: PyQpForm,
        #[pyo3(from_py_with = crate::convert::real_or_none)] primal_residual: Option<f64>,
        #[pyo3(from_py_with = crate::convert::real_or_none)] dual_residual: Option<f64>,
        #[pyo3(from_py_with = crate::convert::real_or_none)] duality_gap: Option<f64>,
        #[pyo3(from_py_with = crate::convert::count32)] qp_iterations: u32,
        timings: PyTimings,
        #[pyo3(from_py_with = crate::convert::real)] cost: f64,
        out_of_budget: bool,
    ) -> Self {
        Self {
            status,
            failure,
            structured_failure,
            qp_form,
            primal_residual,
            dual_residual,
            duality_gap,
            qp_iterations,
            timings,
            cost,
            out_of_budget,
        }
    }
    /// Whether the plan is a fresh QP solution.
    #[getter]
    fn solved(&self) -> bool {
        self.status != PySolverStatus::FALLBACK
    }
    pub(crate) fn __repr__(&self) -> String {
        format!(
            "StepReport(status={}, qp_iterations={}, cost={:.6e}, total_us={:.1})",
            self.status.name(),
            self.qp_iterations,
            self.cost,
            self.timings.total_us
        )
    }
}

impl From<mpc::StepReport> for PyStepReport {
    fn from(r: mpc::StepReport) -> Self {
        let (status, failure) = match r.status {
            SolverStatus::Solved => (PySolverStatus::SOLVED, None),
            SolverStatus::SolvedInaccurate => (PySolverStatus::SOLVED_INACCURATE, None),
            SolverStatus::Acceptable(limit) => (
                PySolverStatus::ACCEPTABLE,
                Some(match limit {
                    mpc::QpLimit::Iterations => PyQpFailure::MAX_ITERATIONS,
                    mpc::QpLimit::Time => PyQpFailure::MAX_TIME,
                }),
            ),
            SolverStatus::Fallback(f) => (PySolverStatus::FALLBACK, Some(f.into())),
        };
        let t = r.timings;
        Self {
            status,
            failure,
            structured_failure: r.structured_failure.map(Into::into),
            qp_form: r.qp_form.into(),
            primal_residual: r.qp_residuals.map(|q| q.primal),
            dual_residual: r.qp_residuals.map(|q| q.dual),
            duality_gap: r.qp_residuals.map(|q| q.gap),
            qp_iterations: r.qp_iterations,
            timings: PyTimings {
                linearization_us: t.linearization_us,
                qp_build_us: t.qp_build_us,
                qp_us: t.qp_us,
                total_us: t.total_us,
            },
            cost: r.cost,
            out_of_budget: r.out_of_budget,
        }
    }
}

/// What `RtiSolver.solve` did.
#[pyclass(module = "metampc._metampc", name = "SqpReport", frozen, get_all, from_py_object)]
#[derive(Clone, Copy)]
pub struct PySqpReport {
    /// Why it stopped.
    pub status: PySqpStatus,
    /// The QP failure, if that is why.
    pub failure: Option<PyQpFailure>,
    /// SQP iterations.
    pub iterations: usize,
    /// Interior-point iterations over all QPs.
    pub qp_iterations: u32,
    /// Infinity norm of the last step.
    pub step_norm: f64,
    /// Cost of the final plan.
    pub cost: f64,
}

#[pymethods]
impl PySqpReport {
    /// Rebuilds a pickled or copied report from its fields, in their order (see
    /// `metampc._pickle`).
    #[staticmethod]
    fn _restore(
        status: PySqpStatus,
        failure: Option<PyQpFailure>,
        #[pyo3(from_py_with = crate::convert::count)] iterations: usize,
        #[pyo3(from_py_with = crate::convert::count32)] qp_iterations: u32,
        #[pyo3(from_py_with = crate::convert::real)] step_norm: f64,
        #[pyo3(from_py_with = crate::convert::real)] cost: f64,
    ) -> Self {
        Self { status, failure, iterations, qp_iterations, step_norm, cost }
    }
    fn __repr__(&self) -> String {
        let status = self.status.name();
        format!(
            "SqpReport(status={status}, iterations={}, qp_iterations={}, step_norm={:.3e}, cost={:.6e})",
            self.iterations, self.qp_iterations, self.step_norm, self.cost
        )
    }
}

impl From<mpc::SqpReport> for PySqpReport {
    fn from(r: mpc::SqpReport) -> Self {
        let (status, failure) = match r.status {
            SqpStatus::Converged => (PySqpStatus::CONVERGED, None),
            SqpStatus::MaxIterations => (PySqpStatus::MAX_ITERATIONS, None),
            SqpStatus::QpFailed(f) => (PySqpStatus::QP_FAILED, Some(f.into())),
        };
        Self {
            status,
            failure,
            iterations: r.iterations,
            qp_iterations: r.qp_iterations,
            step_norm: r.step_norm,
            cost: r.cost,
        }
    }
}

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

fn py_bool(v: bool) -> &'static str {
    if v { "True" } else { "False" }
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

/// A square weight given as its diagonal (1-D) or in full (2-D), as row-major data.
fn weight(obj: &Bound<'_, PyAny>, name: &str, dim: usize) -> PyResult<Vec<f64>> {
    metampc::core::limits::dim("weight dimension", dim).map_err(|e| config_error(e.to_string()))?;
    let ndim: usize = obj.getattr("ndim").and_then(|d| d.extract()).unwrap_or(1);
    if ndim == 2 {
        let w = matrix(obj, name, Some(dim))?;
        if w.rows != dim {
            return Err(bad_input(format!("{name}: expected shape ({dim}, {dim}), got ({}, {})", w.rows, w.cols)));
        }
        Ok(w.data)
    } else {
        Ok(mpc::diag(&vector(obj, name, Some(dim))?))
    }
}

/// A box given as two vectors of `dim` entries (`None` for unbounded).
fn bounds(
    lower: Option<&Bound<'_, PyAny>>,
    upper: Option<&Bound<'_, PyAny>>,
    name: &str,
    dim: usize,
) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let lo = match lower {
        Some(l) => vector(l, &format!("{name}_lower"), Some(dim))?,
        None => vec![f64::NEG_INFINITY; dim],
    };
    let hi = match upper {
        Some(u) => vector(u, &format!("{name}_upper"), Some(dim))?,
        None => vec![f64::INFINITY; dim],
    };
    Ok((lo, hi))
}

/// The optimal control problem of the MPC:
///     min  sum_{k<N} (|x_k - r_k|_Q^2 + |u_k - v_k|_R^2) + |x_N - r_N|_{Q_N}^2 + slack penalty
///     s.t. x_{k+1} = RK4(x_k, u_k, dt),  x_0 = measured state,
///          u_lo <= u_k <= u_hi,  x_lo <= x_k <= x_hi and the soft box on k = 1..N,
///
/// with references `r`, `v` set on the solver. Weights are given as their diagonal (1-D) or in
/// full (2-D), symmetric positive semi-definite. A bound of `None` or `+-inf` is absent.
///
/// Arguments:
///     state_dim: `n`, >= 1.
///     input_dim: `m`.
///     state_weight: `Q`, shape `(n,)` or `(n, n)`.
///     input_weight: `R`, shape `(m,)` or `(m, m)`.
///     horizon: Shooting intervals `N`, >= 1. Default 20.
///     dt: Interval length (s), > 0. Default 0.05.
///     rk4_substeps: RK4 steps per interval, >= 1. Default 1.
///     terminal_weight: `Q_N`, shape `(n,)` or `(n, n)`. Default `Q`.
///     input_lower: Lower input bounds `(m,)`. Default unbounded.
///     input_upper: Upper input bounds `(m,)`. Default unbounded.
///     state_lower: Hard lower state bounds `(n,)`. Default none.
///     state_upper: Hard upper state bounds `(n,)`. Default none.
///     soft_state_lower: Soft lower state bounds `(n,)`, violated at a price. Default none.
///     soft_state_upper: Soft upper state bounds `(n,)`. Default none.
///     slack_linear: Price per unit of violation (L1, exact for large enough values), >= 0.
///         Default 1e3.
///     slack_quadratic: Price per squared unit of violation, >= 0 (not both zero). Default 1e3.
///
/// Raises:
///     BadInputError: If a weight or bound has the wrong shape or dtype.
///     ConfigurationError: If the problem is not well posed: `n`, `horizon` or `rk4_substeps`
///         of 0, `dt <= 0`, a weight that is not finite, symmetric and positive semi-definite,
///         a lower bound above its upper bound, or both slack prices zero.
#[pyclass(module = "metampc._metampc", name = "Ocp", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyOcp {
    pub(crate) inner: Ocp,
}

#[pymethods]
impl PyOcp {
    #[new]
    #[pyo3(signature = (state_dim, input_dim, state_weight, input_weight, *, horizon = 20, dt = 0.05,
        rk4_substeps = 1, terminal_weight = None, input_lower = None, input_upper = None, state_lower = None,
        state_upper = None, soft_state_lower = None, soft_state_upper = None, slack_linear = 1e3,
        slack_quadratic = 1e3))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        #[pyo3(from_py_with = crate::convert::count)] state_dim: usize,
        #[pyo3(from_py_with = crate::convert::count)] input_dim: usize,
        state_weight: &Bound<'_, PyAny>,
        input_weight: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = crate::convert::count)] horizon: usize,
        #[pyo3(from_py_with = crate::convert::real)] dt: f64,
        #[pyo3(from_py_with = crate::convert::count)] rk4_substeps: usize,
        terminal_weight: Option<&Bound<'_, PyAny>>,
        input_lower: Option<&Bound<'_, PyAny>>,
        input_upper: Option<&Bound<'_, PyAny>>,
        state_lower: Option<&Bound<'_, PyAny>>,
        state_upper: Option<&Bound<'_, PyAny>>,
        soft_state_lower: Option<&Bound<'_, PyAny>>,
        soft_state_upper: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::real)] slack_linear: f64,
        #[pyo3(from_py_with = crate::convert::real)] slack_quadratic: f64,
    ) -> PyResult<Self> {
        let (n, m) = (state_dim, input_dim);
        let (u_lo, u_hi) = bounds(input_lower, input_upper, "input", m)?;
        let mut b = Ocp::builder(n, m)
            .horizon(horizon)
            .dt(dt)
            .rk4_substeps(rk4_substeps)
            .state_weight(&weight(state_weight, "state_weight", n)?)
            .input_weight(&weight(input_weight, "input_weight", m)?)
            .input_bounds(&u_lo, &u_hi);
        if let Some(t) = terminal_weight {
            b = b.terminal_weight(&weight(t, "terminal_weight", n)?);
        }
        if state_lower.is_some() || state_upper.is_some() {
            let (lo, hi) = bounds(state_lower, state_upper, "state", n)?;
            b = b.state_bounds(&lo, &hi);
        }
        if soft_state_lower.is_some() || soft_state_upper.is_some() {
            let (lo, hi) = bounds(soft_state_lower, soft_state_upper, "soft_state", n)?;
            b = b.soft_state_bounds(&lo, &hi, SlackPenalty { linear: slack_linear, quadratic: slack_quadratic });
        }
        Ok(Self { inner: b.build().map_err(mpc_error)? })
    }

    /// The paper's cart-pole problem: N = 20 intervals of 0.05 s, `Q = diag(5, 0.1, 5, 0.1)` on
    /// every stage and at the end, `R = 0.1`, force within +-10 N (docs/protocol.md, "Experiments").
    #[staticmethod]
    fn paper_cartpole() -> PyResult<Self> {
        Ok(Self { inner: Ocp::paper_cartpole().map_err(mpc_error)? })
    }
    /// The paper's quadrotor problem, shared by stabilization and tracking: N = 20 intervals of
    /// 0.05 s, `Q = diag(5, 0.1, 5, 0.1, 0.1, 0.1)` on every stage and at the end,
    /// `R = diag(0.1, 0.1)`, each thrust within [0.05632, 0.29668] N (docs/protocol.md,
    /// "Experiments").
    #[staticmethod]
    fn paper_quadrotor() -> PyResult<Self> {
        Ok(Self { inner: Ocp::paper_quadrotor(&QuadrotorParams::default()).map_err(mpc_error)? })
    }

    /// State dimension `n`.
    #[getter]
    fn state_dim(&self) -> usize {
        self.inner.state_dim()
    }
    /// Input dimension `m`.
    #[getter]
    fn input_dim(&self) -> usize {
        self.inner.input_dim()
    }
    /// Shooting intervals `N`.
    #[getter]
    fn horizon(&self) -> usize {
        self.inner.horizon()
    }
    /// Interval length in seconds.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt()
    }
    /// RK4 substeps per interval.
    #[getter]
    fn rk4_substeps(&self) -> usize {
        self.inner.rk4_substeps()
    }
    /// `Q` (n, n).
    #[getter]
    fn state_weight<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let n = self.inner.state_dim();
        to_matrix(py, self.inner.state_weight().to_vec(), n, n)
    }
    /// `R` (m, m).
    #[getter]
    fn input_weight<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self.inner.input_dim();
        to_matrix(py, self.inner.input_weight().to_vec(), m, m)
    }
    /// `Q_N` (n, n).
    #[getter]
    fn terminal_weight<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let n = self.inner.state_dim();
        to_matrix(py, self.inner.terminal_weight().to_vec(), n, n)
    }
    /// Lower input bounds.
    #[getter]
    fn input_lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_vector(py, self.inner.input_lower().to_vec())
    }
    /// Upper input bounds.
    #[getter]
    fn input_upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_vector(py, self.inner.input_upper().to_vec())
    }
    fn __repr__(&self) -> String {
        format!(
            "Ocp(state_dim={}, input_dim={}, horizon={}, dt={})",
            self.inner.state_dim(),
            self.inner.input_dim(),
            self.inner.horizon(),
            self.inner.dt()
        )
    }
}

/// User path constraints `g(x, u) <= 0` as a Python callable returning `(g, dg/dx, dg/du)`.
struct CallableConstraint {
    g: Py<PyAny>,
    dim: usize,
    n: usize,
    m: usize,
}

impl PathConstraint for CallableConstraint {
    fn dim(&self) -> usize {
        self.dim
    }
    fn eval(&mut self, x: &[f64], u: &[f64], g: &mut [f64], dgdx: &mut [f64], dgdu: &mut [f64]) -> mpc::Result<()> {
        Python::attach(|py| {
            let fail = |e: PyErr| MpcError::Constraint(e.to_string());
            let r = self.g.call1(py, (to_vector(py, x.to_vec()), to_vector(py, u.to_vec()))).map_err(fail)?;
            let (gv, gx, gu): (Bound<'_, PyAny>, Bound<'_, PyAny>, Bound<'_, PyAny>) = r
                .extract(py)
                .map_err(|_| MpcError::Constraint("the constraint must return (g, dg/dx, dg/du)".into()))?;
            g.copy_from_slice(&vector(&gv, "g", Some(self.dim)).map_err(fail)?);
            let gxm = matrix(&gx, "dg/dx", Some(self.n)).map_err(fail)?;
            if gxm.rows != self.dim {
                return Err(MpcError::Constraint(format!("dg/dx: expected ({}, {}) rows", self.dim, self.n)));
            }
            dgdx.copy_from_slice(&gxm.data);
            if self.m > 0 {
                let gum = matrix(&gu, "dg/du", Some(self.m)).map_err(fail)?;
                if gum.rows != self.dim {
                    return Err(MpcError::Constraint(format!("dg/du: expected ({}, {}) rows", self.dim, self.m)));
                }
                dgdu.copy_from_slice(&gum.data);
            }
            Ok(())
        })
    }
}

/// The real-time-iteration MPC solver: Gauss-Newton SQP with one QP per control step (Diehl's
/// RTI). The QP is solved by a Riccati interior-point method when the problem has only input
/// and hard state boxes (the paper's problems), else by Clarabel (`settings.qp_form`,
/// `last_report.qp_form` says which solved a step).
///
/// Per control step either `step(x)`, or `prepare()` before the measurement arrives and
/// `feedback(x)` after it. Construction allocates everything; the steps allocate nothing but
/// the returned arrays (pass `out=` to `feedback`/`step` to avoid even that). A QP failure is
/// never an exception: the shifted previous plan is returned, clamped to the bounds, and
/// `last_report.status` is `FALLBACK`. The GIL is released while the solver works. Before the
/// first step the plan is all zeros; `initialize` or `set_initial_guess` gives a better start.
///
/// Threads: one RtiSolver serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own RtiSolver, or put a lock around a shared one.
///
/// Arguments:
///     ocp: The problem (copied in).
///     dynamics: A `Dynamics` or a `ResidualDynamics` (copied in; change the residual's weights
///         with `set_weights`).
///     settings: Solver settings. Default `RtiSettings()`.
///     constraint: Optional path constraint `g(x, u) -> (g (c,), dg/dx (c, n), dg/du (c, m))`
///         with `g <= 0` imposed on stages `0..N-1`.
///     constraint_dim: `c`, needed with `constraint`.
///
/// Raises:
///     BadInputError: If `dynamics` is neither model type.
///     ConfigurationError: If a setting is out of its range, the model's dimensions differ
///         from the problem's, or `constraint` comes without a positive `constraint_dim`.
///     SolverError: If the QP solver refuses the problem data.
#[pyclass(module = "metampc._metampc", name = "RtiSolver")]
pub struct PyRtiSolver {
    inner: Mutex<RtiSolver<SolverModel>>,
    n: usize,
    m: usize,
    horizon: usize,
}

impl PyRtiSolver {
    fn solver(&mut self) -> &mut RtiSolver<SolverModel> {
        self.inner.get_mut().unwrap_or_else(|p| p.into_inner())
    }
    /// `out` checked to hold `m` values, or a new array.
    fn input_array<'py>(
        &self,
        py: Python<'py>,
        out: Option<Bound<'py, PyArray1<f64>>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        match out {
            Some(o) if o.len() == self.m => Ok(o),
            Some(o) => Err(bad_input(format!("out: expected shape ({},), got ({},)", self.m, o.len()))),
            None => Ok(PyArray1::zeros(py, self.m, false)),
        }
    }

    /// Runs `f` with the GIL released on the solver and a writable view of `array`.
    fn with_input<'py, T: Send>(
        &mut self,
        py: Python<'py>,
        array: &Bound<'py, PyArray1<f64>>,
        f: impl FnOnce(&mut RtiSolver<SolverModel>, &mut [f64]) -> mpc::Result<T> + Send,
    ) -> PyResult<T> {
        let mut rw = array.try_readwrite().map_err(|e| bad_input(format!("out: {e}")))?;
        let u = rw.as_slice_mut().map_err(|_| bad_input("out: expected a contiguous array"))?;
        let solver = self.solver();
        detach(py, || f(solver, u))?.map_err(mpc_error)
    }
}

fn build_solver(
    ocp: &PyOcp,
    dynamics: &Bound<'_, PyAny>,
    constraint: Option<(Py<PyAny>, usize)>,
    settings: RtiSettings,
) -> PyResult<RtiSolver<SolverModel>> {
    let (n, m) = (ocp.inner.state_dim(), ocp.inner.input_dim());
    let model = if let Ok(d) = dynamics.cast::<PyDynamics>() {
        SolverModel::Nominal(crate::errors::shared(d)?.model.clone())
    } else if let Ok(d) = dynamics.cast::<PyResidualDynamics>() {
        SolverModel::Residual(crate::errors::shared(d)?.model.clone())
    } else {
        let got = dynamics.get_type().name()?;
        return Err(bad_input(format!("dynamics: expected Dynamics or ResidualDynamics, got {got}")));
    };
    let ocp = ocp.inner.clone();
    let solver = match constraint {
        Some((g, dim)) => {
            RtiSolver::with_constraint(ocp, model, Box::new(CallableConstraint { g, dim, n, m }), settings)
        }
        None => RtiSolver::new(ocp, model, settings),
    };
    solver.map_err(mpc_error)
}

#[pymethods]
impl PyRtiSolver {
    #[new]
    #[pyo3(signature = (ocp, dynamics, settings = None, constraint = None, constraint_dim = None))]
    fn new(
        ocp: &PyOcp,
        dynamics: &Bound<'_, PyAny>,
        settings: Option<PyRtiSettings>,
        constraint: Option<Py<PyAny>>,
        #[pyo3(from_py_with = crate::convert::count_or_none)] constraint_dim: Option<usize>,
    ) -> PyResult<Self> {
        let settings = settings.unwrap_or_default().inner;
        let constraint = match (constraint, constraint_dim) {
            (Some(g), Some(dim)) if dim > 0 => Some((g, dim)),
            (Some(_), _) => {
                return Err(crate::errors::config_error("constraint_dim: a positive count is needed with constraint"));
            }
            (None, _) => None,
        };
        let inner = build_solver(ocp, dynamics, constraint, settings)?;
        Ok(Self {
            inner: Mutex::new(inner),
            n: ocp.inner.state_dim(),
            m: ocp.inner.input_dim(),
            horizon: ocp.inner.horizon(),
        })
    }

    /// The problem.
    #[getter]
    fn ocp(slf: &Bound<'_, Self>) -> PyResult<PyOcp> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        Ok((|| -> PyOcp { PyOcp { inner: this.solver().ocp().clone() } })())
    }
    /// The QP form in use (`AUTO` resolved).
    #[getter]
    fn qp_form(slf: &Bound<'_, Self>) -> PyResult<PyQpForm> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        Ok((|| -> PyQpForm { this.solver().qp_form().into() })())
    }
    /// Whether the model has a residual network.
    #[getter]
    fn has_residual(slf: &Bound<'_, Self>) -> PyResult<bool> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        Ok((|| -> bool { matches!(this.solver().dynamics(), SolverModel::Residual(_)) })())
    }

    /// Preparation phase: move the plan by the warm-start policy, linearize the model along it and
    /// build the QP. Needs no measurement, so it can run while waiting for one.
    ///
    /// Raises:
    ///     BadInputError: If the linearization is not finite (the next `feedback` then falls back).
    ///     SolverError: If the model or path constraint raised (the next `feedback` then falls back).
    fn prepare(slf: &Bound<'_, Self>, py: Python<'_>) -> PyResult<()> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<()> {
            let solver = this.solver();
            detach(py, || solver.prepare())?.map_err(mpc_error)
        })()
    }
    /// Feedback phase: embed the measured state, solve the QP and return the plan's first input.
    /// A QP failure is not an error: the step falls back and `last_report` says so.
    ///
    /// Arguments:
    ///     x0: Measured state, shape `(n,)`.
    ///     out: Optional float64 array `(m,)` to write the input into (no allocation).
    ///
    /// Returns:
    ///     The input `u0`, shape `(m,)` (`out` itself if given).
    ///
    /// Raises:
    ///     BadInputError: If `x0` or `out` has the wrong shape or dtype, or `x0` is not finite
    ///         (nothing is solved).
    #[pyo3(signature = (x0, out = None))]
    fn feedback<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        x0: &Bound<'py, PyAny>,
        out: Option<Bound<'py, PyArray1<f64>>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<Bound<'py, PyArray1<f64>>> {
            let x = vector(x0, "x0", Some(this.n))?;
            let array = this.input_array(py, out)?;
            this.with_input(py, &array, |solver, u| solver.feedback(&x, u))?;
            Ok(array)
        })()
    }
    /// One control step, `prepare()` then `feedback(x0)`. A failed preparation is reported as a
    /// fallback in `last_report`, not raised.
    ///
    /// Arguments:
    ///     x0: Measured state, shape `(n,)`.
    ///     out: Optional float64 array `(m,)` to write the input into (no allocation).
    ///
    /// Returns:
    ///     The input `u0`, shape `(m,)` (`out` itself if given).
    ///
    /// Raises:
    ///     BadInputError: If `x0` or `out` has the wrong shape or dtype, or `x0` is not finite.
    #[pyo3(signature = (x0, out = None))]
    fn step<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        x0: &Bound<'py, PyAny>,
        out: Option<Bound<'py, PyArray1<f64>>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<Bound<'py, PyArray1<f64>>> {
            let x = vector(x0, "x0", Some(this.n))?;
            let array = this.input_array(py, out)?;
            this.with_input(py, &array, |solver, u| solver.step(&x, u))?;
            Ok(array)
        })()
    }
    /// Gauss-Newton SQP to convergence from `x0`, with the offline QP settings (for offline use,
    /// e.g. a reference solution). The plan is left in `predicted_states` / `predicted_inputs`.
    ///
    /// Arguments:
    ///     x0: Initial state, shape `(n,)`.
    ///
    /// Returns:
    ///     An `SqpReport`; a QP failure is its status, not an exception.
    ///
    /// Raises:
    ///     BadInputError: If `x0` has the wrong shape or dtype or is not finite.
    ///     SolverError: If the model raised.
    ///     KeyboardInterrupt: On Ctrl-C, between SQP iterations; the plan is that of the last
    ///         finished iteration.
    fn solve(slf: &Bound<'_, Self>, py: Python<'_>, x0: &Bound<'_, PyAny>) -> PyResult<PySqpReport> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<PySqpReport> {
            let x = vector(x0, "x0", Some(this.n))?;
            let solver = this.solver();
            let report = detach_interruptible(py, |stop| solver.solve_interruptible(&x, stop))?;
            Ok(report.map_err(mpc_error)?.into())
        })()
    }
    /// Initializes the plan of a new episode as `settings.initial_plan` says: `x0` at every
    /// stage (`HOLD`, the default), or the solver's model simulated from `x0` under the input
    /// guess (`ROLLOUT`; where the simulation fails or overflows, the plan holds its last
    /// finite state), or the plan of `set_initial_guess` (`GUESS`). Inputs are the guess
    /// clamped to the box.
    ///
    /// Arguments:
    ///     x0: Initial state, shape `(n,)`.
    ///     u: The input guess, shape `(m,)`.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
    fn initialize(slf: &Bound<'_, Self>, x0: &Bound<'_, PyAny>, u: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<()> {
            let (x, uv) = (vector(x0, "x0", Some(this.n))?, vector(u, "u", Some(this.m))?);
            this.solver().initialize(&x, &uv).map_err(mpc_error)
        })()
    }
    /// Sets the plan the next `prepare()` linearizes along.
    ///
    /// Arguments:
    ///     states: States, shape `(N+1, n)`.
    ///     inputs: Inputs, shape `(N, m)`.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
    fn set_initial_guess(slf: &Bound<'_, Self>, states: &Bound<'_, PyAny>, inputs: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<()> {
            let (n, m, h) = (this.n, this.m, this.horizon);
            let xs = matrix(states, "states", Some(n))?;
            crate::convert::expect_rows(&xs, "states", h + 1)?;
            let us = matrix(inputs, "inputs", Some(m))?;
            crate::convert::expect_rows(&us, "inputs", h)?;
            this.solver().set_initial_guess(&xs.data, &us.data).map_err(mpc_error)
        })()
    }
    /// Sets the references the cost tracks, used from the next `prepare()`.
    ///
    /// Arguments:
    ///     x_ref: State reference: shape `(n,)` for every stage or `(N+1, n)` per stage.
    ///     u_ref: Input reference: shape `(m,)` or `(N, m)`. Default unchanged (zeros at first).
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
    #[pyo3(signature = (x_ref, u_ref = None))]
    fn set_reference(
        slf: &Bound<'_, Self>,
        x_ref: &Bound<'_, PyAny>,
        u_ref: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<()> {
            let (n, m, h) = (this.n, this.m, this.horizon);
            let x = per_stage(x_ref, h + 1, n, "x_ref")?;
            let u = u_ref.map(|u| per_stage(u, h, m, "u_ref")).transpose()?;
            let s = this.solver();
            s.set_state_reference(&x).map_err(mpc_error)?;
            if let Some(u) = u {
                s.set_input_reference(&u).map_err(mpc_error)?;
            }
            Ok(())
        })()
    }
    /// State reference (N+1, n).
    #[getter]
    fn state_reference<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<Bound<'py, PyAny>> {
            let (n, h) = (this.n, this.horizon);
            let data = this.solver().state_reference().to_vec();
            to_matrix(py, data, h + 1, n)
        })()
    }
    /// Input reference (N, m).
    #[getter]
    fn input_reference<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<Bound<'py, PyAny>> {
            let (m, h) = (this.m, this.horizon);
            let data = this.solver().input_reference().to_vec();
            to_matrix(py, data, h, m)
        })()
    }
    /// Predicted states of the last plan (N+1, n).
    #[getter]
    fn predicted_states<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<Bound<'py, PyAny>> {
            let (n, h) = (this.n, this.horizon);
            let data = this.solver().predicted_states().to_vec();
            to_matrix(py, data, h + 1, n)
        })()
    }
    /// Inputs of the last plan (N, m).
    #[getter]
    fn predicted_inputs<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<Bound<'py, PyAny>> {
            let (m, h) = (this.m, this.horizon);
            let data = this.solver().predicted_inputs().to_vec();
            to_matrix(py, data, h, m)
        })()
    }
    /// Slacks of the soft state box (N, number of soft components).
    #[getter]
    fn slacks<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<Bound<'py, PyAny>> {
            let h = this.horizon;
            let (data, cols) = {
                let s = this.solver();
                (s.slacks().to_vec(), s.soft_components().len())
            };
            to_matrix(py, data, h, cols)
        })()
    }
    /// Report of the last control step (`None` before the first).
    #[getter]
    fn last_report(slf: &Bound<'_, Self>) -> PyResult<Option<PyStepReport>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        Ok((|| -> Option<PyStepReport> { this.solver().last_report().copied().map(Into::into) })())
    }
    /// The multipliers of the input box in the last QP (>= 0, zero where a bound is inactive).
    ///
    /// Returns:
    ///     `(upper, lower)`, each of shape `(N, m)`.
    fn input_bound_multipliers<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
            let (m, h) = (this.m, this.horizon);
            let (mut up, mut lo) = (vec![0.0; h * m], vec![0.0; h * m]);
            this.solver().input_bound_multipliers(&mut up, &mut lo).map_err(mpc_error)?;
            Ok((to_matrix(py, up, h, m)?, to_matrix(py, lo, h, m)?))
        })()
    }
    /// Copies new weights into the solver's residual network in place; the next `prepare()`
    /// linearizes with them.
    ///
    /// Arguments:
    ///     params: Flat float64 parameters, shape `(num_params,)`.
    ///
    /// Raises:
    ///     ConfigurationError: If the solver's model has no residual network.
    ///     BadInputError: If `params` has the wrong length or dtype or is not finite.
    fn set_weights(slf: &Bound<'_, Self>, params: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<()> {
            let Some(residual) = this.solver().dynamics_mut().residual_mut() else {
                return Err(crate::errors::config_error("set_weights: this solver's model has no residual network"));
            };
            let p = vector(params, "params", Some(residual.mlp().architecture().num_params()))?;
            residual.set_weights(&p).map_err(crate::errors::dynamics_error)
        })()
    }
    /// Turns the residual network on or off (off: the nominal model alone).
    ///
    /// Arguments:
    ///     on: Whether the residual is added.
    ///
    /// Raises:
    ///     ConfigurationError: If the solver's model has no residual network.
    fn set_residual_enabled(slf: &Bound<'_, Self>, on: bool) -> PyResult<()> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<()> {
            let Some(residual) = this.solver().dynamics_mut().residual_mut() else {
                return Err(crate::errors::config_error(
                    "set_residual_enabled: this solver's model has no residual network",
                ));
            };
            residual.set_residual_enabled(on);
            Ok(())
        })()
    }
    /// Evaluates the solver's own copy of the model.
    ///
    /// Arguments:
    ///     x: State, shape `(n,)`.
    ///     u: Input, shape `(m,)`.
    ///
    /// Returns:
    ///     `f(x, u)`, shape `(n,)`.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
    ///     SolverError: If a Python callable model raised.
    fn model_derivative<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        (|| -> PyResult<Bound<'py, PyArray1<f64>>> {
            let (xv, uv) = (vector(x, "x", Some(this.n))?, vector(u, "u", Some(this.m))?);
            let mut out = vec![0.0; this.n];
            this.solver().dynamics_mut().eval(&xv, &uv, &mut out).map_err(crate::errors::dynamics_error)?;
            Ok(to_vector(py, out))
        })()
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        Ok((|| -> String {
            let kind =
                if matches!(this.solver().dynamics(), SolverModel::Residual(_)) { "residual" } else { "nominal" };
            format!("RtiSolver(n={}, m={}, horizon={}, model={kind})", this.n, this.m, this.horizon)
        })())
    }
}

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
    m.add_class::<PyQpSettings>()?;
    m.add_class::<PyRtiSettings>()?;
    m.add_class::<PyOcp>()?;
    m.add_class::<PyRtiSolver>()?;
    Ok(())
}
