//! The MPC's enums and reports: statuses, failures, forms, timings, `StepReport`, `SqpReport`.

// Enum members are named in Python's UPPER_CASE style.
#![allow(non_camel_case_types, clippy::upper_case_acronyms)]

use metampc::mpc::{self as mpc, InitialPlan, QpFailure, QpForm, SolverStatus, SqpStatus, WarmStart};
use pyo3::prelude::*;

mirror_enum! {
    /// Outcome class of a control step (`StepReport.status`).
    "SolverStatus": PySolverStatus {
        /// The QP was solved to tolerance.
        SOLVED,
        /// The QP was solved to reduced accuracy; its step was taken.
        SOLVED_INACCURATE,
        /// A limit stopped the QP at an iterate within the acceptable tolerance; its step
        /// was taken, and `StepReport.failure` names the limit (`MAX_ITERATIONS`, `MAX_TIME`).
        ACCEPTABLE,
        /// No usable QP step: the shifted previous plan, inputs clamped to their box, was
        /// returned; `StepReport.failure` says why.
        FALLBACK,
    }
}

mirror_enum! {
    /// Why a control step fell back (`StepReport.failure`) or `solve` stopped
    /// (`SqpReport.failure`).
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
        /// The structured path's Riccati factorization met a matrix that is not
        /// numerically positive definite.
        NOT_POSITIVE_DEFINITE = NotPositiveDefinite,
        /// The step contained a NaN or infinity.
        NON_FINITE_STEP = NonFiniteStep,
        /// The dynamics or constraints could not be linearized (an error or a
        /// non-finite value along the plan).
        LINEARIZATION_FAILED = LinearizationFailed,
        /// `feedback` was called without a successful `prepare`.
        NOT_PREPARED = NotPrepared,
    }
}

mirror_enum! {
    /// Why `RtiSolver.solve` stopped (`SqpReport.status`).
    "SqpStatus": PySqpStatus {
        /// The step's infinity norm fell below `sqp_tolerance`.
        CONVERGED,
        /// `sqp_max_iterations` was reached first.
        MAX_ITERATIONS,
        /// A QP failed; the iterate before it is kept.
        QP_FAILED,
    }
}

mirror_enum! {
    /// How the QP of a control step is posed (`RtiSettings.qp_form`).
    "QpForm": PyQpForm <=> QpForm {
        /// RICCATI for problems with input and hard state boxes only, else the Clarabel form with
        /// the smaller estimated factorization cost, chosen at construction. The default.
        AUTO = Auto,
        /// States eliminated: `N m` variables and a dense Hessian; best for short horizons
        /// and few inputs.
        CONDENSED = Condensed,
        /// States and inputs as variables with a banded KKT system; best for long horizons.
        SPARSE = Sparse,
        /// The sparse QP solved by a Riccati-recursion interior-point method, with Clarabel as
        /// its fallback; boxes only (a soft box or path constraints raise ConfigurationError).
        RICCATI = Riccati,
    }
}

mirror_enum! {
    /// How the next linearization point comes from the last solution (`RtiSettings.warm_start`).
    "WarmStart": PyWarmStart <=> WarmStart {
        /// Shift the plan by one stage, repeating the last stage (receding horizon). The
        /// default.
        SHIFT = Shift,
        /// Keep the plan as it is (RTI iterated on a fixed problem).
        KEEP = Keep,
    }
}

mirror_enum! {
    /// How the first plan of an episode is built (`RtiSettings.initial_plan`, used by
    /// `RtiSolver.initialize` and `AdaptiveController.start_episode`).
    "InitialPlan": PyInitialPlan <=> InitialPlan {
        /// The measured state at every stage, the input guess at every input (what acados does at
        /// creation). A wrong model cannot spoil it. The default.
        HOLD = Hold,
        /// The model simulated from the measured state under the input guess; right when the
        /// model is trusted over the horizon. From an unadapted learned model it can start the
        /// controller in a bad local solution (docs/decisions.md, "The initial plan").
        ROLLOUT = Rollout,
        /// The plan last set by `RtiSolver.set_initial_guess` (zeros at construction), whatever
        /// the measured state: acados' iterate at creation (the authors' preset).
        GUESS = Guess,
    }
}

py_report! {
    /// Wall-clock times of one control step, in microseconds.
    "Timings": PyTimings from mpc::Timings {
        /// RK4 with sensitivities along the horizon.
        linearization_us: f64,
        /// Condensing or filling the QP blocks.
        qp_build_us: f64,
        /// Initial-state terms and the QP solve.
        qp_us: f64,
        /// `prepare()` plus `feedback()`.
        total_us: f64,
    }
    repr(s) format!(
        "Timings(linearization_us={:.1}, qp_build_us={:.1}, qp_us={:.1}, total_us={:.1})",
        s.linearization_us, s.qp_build_us, s.qp_us, s.total_us
    );
}

py_report! {
    /// What a control step did.
    "StepReport": PyStepReport {
        /// Outcome class.
        status: PySolverStatus,
        /// Why the QP failed, for a fallback; the limit that stopped it, for an acceptable step.
        failure: Option<PyQpFailure>,
        /// Why the structured (Riccati) path handed the QP to Clarabel, if it did.
        structured_failure: Option<PyQpFailure>,
        /// The QP form that gave the step.
        qp_form: PyQpForm,
        /// Primal infeasibility of the QP iterate the step took, relative, as the backend that
        /// solved it (`qp_form`) measures it; None for a fallback.
        primal_residual: Option<f64>,
        /// Dual infeasibility (stationarity) of that iterate, relative; None for a fallback.
        dual_residual: Option<f64>,
        /// Its complementarity: the Riccati path's mean `s lambda` over the cost's scale, or
        /// Clarabel's duality gap (the smaller of its absolute and relative measures); None for a
        /// fallback.
        duality_gap: Option<f64>,
        /// Interior-point iterations.
        qp_iterations: u32,
        /// Timings.
        timings: PyTimings,
        /// Cost of the returned plan.
        cost: f64,
        /// Whether the step ran into `RtiSettings.step_budget`: its linearization or QP was stopped
        /// at the deadline, or it ended after it.
        out_of_budget: bool,
    }
    repr(s) format!(
        "StepReport(status={}, qp_iterations={}, cost={:.6e}, total_us={:.1})",
        s.status.name(),
        s.qp_iterations,
        s.cost,
        s.timings.total_us
    );
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            ("solved", "bool"),
        ]
    }
    /// Whether the plan is a fresh QP solution.
    #[getter]
    fn solved(&self) -> bool {
        self.status != PySolverStatus::FALLBACK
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
        Self {
            status,
            failure,
            structured_failure: r.structured_failure.map(Into::into),
            qp_form: r.qp_form.into(),
            primal_residual: r.qp_residuals.map(|q| q.primal),
            dual_residual: r.qp_residuals.map(|q| q.dual),
            duality_gap: r.qp_residuals.map(|q| q.gap),
            qp_iterations: r.qp_iterations,
            timings: r.timings.into(),
            cost: r.cost,
            out_of_budget: r.out_of_budget,
        }
    }
}

py_report! {
    /// What `RtiSolver.solve` did.
    "SqpReport": PySqpReport {
        /// Why it stopped.
        status: PySqpStatus,
        /// The QP failure, if that is why.
        failure: Option<PyQpFailure>,
        /// SQP iterations.
        iterations: usize,
        /// Interior-point iterations over all QPs.
        qp_iterations: u32,
        /// Infinity norm of the last step.
        step_norm: f64,
        /// Cost of the final plan.
        cost: f64,
    }
    repr(s) format!(
        "SqpReport(status={}, iterations={}, qp_iterations={}, step_norm={:.3e}, cost={:.6e})",
        s.status.name(),
        s.iterations,
        s.qp_iterations,
        s.step_norm,
        s.cost
    );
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
