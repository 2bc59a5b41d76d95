//! What a control step and an offline solve report: typed statuses, iteration counts, timings
//! and the cost of the returned plan.

use crate::qp::{QpFailure, QpForm, QpLimit, QpOutcome, QpResiduals};

/// Outcome of a control step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum SolverStatus {
    /// The QP was solved to tolerance.
    Solved,
    /// The QP was solved to reduced accuracy; the step was taken.
    SolvedInaccurate,
    /// A limit stopped the QP before its tolerance, at an iterate that is primal feasible and
    /// within the acceptable tolerance (what HPIPM returns at its iteration cap and acados
    /// applies); the step was taken.
    Acceptable(QpLimit),
    /// No usable QP step: the shifted previous plan (inputs clamped) was returned instead.
    Fallback(QpFailure),
}

impl SolverStatus {
    /// Whether the returned plan is a fresh QP solution.
    pub fn is_solved(&self) -> bool {
        matches!(self, SolverStatus::Solved | SolverStatus::SolvedInaccurate | SolverStatus::Acceptable(_))
    }
}

/// Wall-clock times of one control step, in microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Timings {
    /// RK4 with sensitivities along the horizon (dynamics and network evaluations).
    pub linearization_us: f64,
    /// Building the QP: condensing (condensed form) or filling the stage blocks (sparse form).
    pub qp_build_us: f64,
    /// Forming the initial-state terms and solving the QP.
    pub qp_us: f64,
    /// `prepare()` plus `feedback()`.
    pub total_us: f64,
}

/// What a control step did.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StepReport {
    /// Outcome.
    pub status: SolverStatus,
    /// Interior-point iterations of the QP.
    pub qp_iterations: u32,
    /// The QP form that gave the step: [`QpForm::Sparse`] when the structured path handed
    /// the QP to its Clarabel fallback.
    pub qp_form: QpForm,
    /// Why the structured path ([`QpForm::Riccati`]) handed this QP to Clarabel, if it did
    /// (the step's status is then Clarabel's).
    pub structured_failure: Option<QpFailure>,
    /// The residuals of the QP iterate the step took, as the backend that solved it
    /// ([`StepReport::qp_form`]) measured them; none for a fallback.
    #[cfg_attr(feature = "serde", serde(default))]
    pub qp_residuals: Option<QpResiduals>,
    /// Timings.
    pub timings: Timings,
    /// Cost of the returned plan (stage, terminal and slack terms).
    pub cost: f64,
    /// Whether the step ran into [`RtiSettings::step_budget`](crate::RtiSettings::step_budget):
    /// its linearization or QP was stopped at the deadline, or it ended after it.
    #[cfg_attr(feature = "serde", serde(default))]
    pub out_of_budget: bool,
}

/// Why [`RtiSolver::solve`](crate::RtiSolver::solve) stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum SqpStatus {
    /// The step fell below the tolerance.
    Converged,
    /// The iteration limit was reached first.
    MaxIterations,
    /// A QP failed; the iterate before it is kept.
    QpFailed(QpFailure),
}

/// What [`RtiSolver::solve`](crate::RtiSolver::solve) did.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SqpReport {
    /// Why it stopped.
    pub status: SqpStatus,
    /// SQP iterations.
    pub iterations: usize,
    /// Interior-point iterations over all QPs.
    pub qp_iterations: u32,
    /// Infinity norm of the last step.
    pub step_norm: f64,
    /// Cost of the final plan.
    pub cost: f64,
}

/// The status of a control step whose QP ended with `outcome`.
pub(crate) fn step_status(outcome: &QpOutcome) -> SolverStatus {
    match (outcome.failure, outcome.at_limit) {
        (Some(failure), _) => SolverStatus::Fallback(failure),
        (None, Some(limit)) => SolverStatus::Acceptable(limit),
        (None, None) if outcome.inaccurate => SolverStatus::SolvedInaccurate,
        (None, None) => SolverStatus::Solved,
    }
}
