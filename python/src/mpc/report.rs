//! The MPC's enums and reports: statuses, failures, forms, timings, `StepReport`, `SqpReport`.

// Enum members are named in Python's UPPER_CASE style.
#![allow(non_camel_case_types, clippy::upper_case_acronyms)]

use metampc::mpc::{self as mpc, InitialPlan, QpFailure, QpForm, SolverStatus, SqpStatus, WarmStart};
use pyo3::prelude::*;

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
