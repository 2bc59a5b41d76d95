//! What the two QP forms share: their settings, the linearization they are built from, the
//! outcome of a solve, and the [`QpBackend`] interface the RTI solver drives them through.
//!
//! A backend poses the QP of one Gauss-Newton SQP iteration for the steps
//! `dx_k = x_k - xb_k`, `du_k = u_k - ub_k` around the guess `(xb, ub)`. `build` runs in
//! `prepare()`, before the state is measured, and does everything that does not depend on it;
//! `solve(dx0)` runs in `feedback()` with `dx_0 = x(t) - xb_0` and only embeds that and solves.
//! The forms differ in what they keep as variables: the condensed QP (`condensed.rs`) only the
//! inputs, the sparse QP (`sparse.rs`) every stage's states and inputs.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolution, DefaultSolver, SolverStatus as ClarabelStatus, SupportedConeT,
};
use metampc_core::InvalidSetting;

use crate::error::{MpcError, Result};
use crate::ocp::Ocp;
use crate::report::QpFailure;
use crate::rti::QpForm;

/// `f64::INFINITY` ("no limit") as `null`, which JSON can hold where it cannot hold infinity.
#[cfg(feature = "serde")]
mod infinite_as_null {
    pub fn serialize<S: serde::Serializer>(value: &f64, s: S) -> Result<S::Ok, S::Error> {
        if value.is_finite() { s.serialize_f64(*value) } else { s.serialize_none() }
    }
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::INFINITY))
    }
}

/// Settings of the QP solver.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct QpSettings {
    /// Feasibility and duality-gap tolerance (absolute and relative).
    pub tolerance: f64,
    /// Interior-point iteration limit.
    pub max_iterations: u32,
    /// Iterative refinement of the KKT solves (more accurate, slower).
    pub iterative_refinement: bool,
    /// Time limit of one QP solve in seconds (`f64::INFINITY` for none).
    #[cfg_attr(feature = "serde", serde(with = "infinite_as_null"))]
    pub time_limit: f64,
    /// Ruiz equilibration of the QP data (off by default). Clarabel computes the scaling once,
    /// from the first QP, and keeps it across the in-place updates, where it goes stale and
    /// costs interior-point iterations; the solution then also depends on the first QP the
    /// solver saw. Off, the condensed form of a badly scaled problem can fail numerically, which
    /// is why [`QpForm::Auto`](crate::QpForm::Auto) poses the quadrotor sparse. Fixed once the
    /// solver is built. Measurements: docs/decisions.md, "No equilibration by default".
    pub equilibrate: bool,
}

impl QpSettings {
    /// Tuned for real-time iteration: tolerance 1e-5, no iterative refinement. (The RTI step is
    /// itself inexact; tighter QPs cost iterations without changing the closed loop.)
    pub fn real_time() -> Self {
        Self {
            tolerance: 1e-5,
            max_iterations: 50,
            iterative_refinement: false,
            time_limit: f64::INFINITY,
            equilibrate: false,
        }
    }
    /// For offline SQP to convergence: tolerance 1e-10 with iterative refinement (unscaled like
    /// [`QpSettings::real_time`], so one solver can switch between the two).
    pub fn accurate() -> Self {
        Self {
            tolerance: 1e-10,
            max_iterations: 100,
            iterative_refinement: true,
            time_limit: f64::INFINITY,
            equilibrate: false,
        }
    }
    /// Checks every setting.
    pub fn validate(&self) -> Result<()> {
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(MpcError::from(InvalidSetting::new(
                "qp tolerance",
                format!("{} must be positive", self.tolerance),
            )));
        }
        if self.max_iterations == 0 {
            return Err(MpcError::from(InvalidSetting::new("qp max_iterations", "must be at least 1")));
        }
        if !(self.time_limit > 0.0) {
            return Err(MpcError::from(InvalidSetting::new("qp time_limit", "must be positive")));
        }
        Ok(())
    }
    pub(crate) fn clarabel(&self) -> DefaultSettings<f64> {
        DefaultSettings::<f64> {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            max_iter: self.max_iterations,
            time_limit: self.time_limit,
            tol_gap_abs: self.tolerance,
            tol_gap_rel: self.tolerance,
            tol_feas: self.tolerance,
            tol_ktratio: self.tolerance.min(1e-6),
            tol_infeas_abs: self.tolerance,
            tol_infeas_rel: self.tolerance,
            iterative_refinement_enable: self.iterative_refinement,
            equilibrate_enable: self.equilibrate,
            ..DefaultSettings::default()
        }
    }
}

/// The linearization that the QP is built from (owned by the solver).
pub(crate) struct Linearization<'a> {
    pub a: &'a [f64],
    pub b: &'a [f64],
    pub defects: &'a [f64],
    pub xb: &'a [f64],
    pub ub: &'a [f64],
    pub x_ref: &'a [f64],
    pub u_ref: &'a [f64],
    /// Path constraints at each stage: values (`N x nc`), `dg/dx` (`N x nc x n`), `dg/du`.
    pub g: &'a [f64],
    pub gx: &'a [f64],
    pub gu: &'a [f64],
}

/// The outcome of one QP solve.
#[derive(Clone, Copy, Debug)]
pub(crate) struct QpOutcome {
    pub failure: Option<QpFailure>,
    pub inaccurate: bool,
    pub iterations: u32,
}

/// Maps Clarabel's status onto [`QpFailure`] and copies a usable solution into `z` and `duals`.
pub(crate) fn clarabel_outcome(sol: &DefaultSolution<f64>, z: &mut [f64], duals: &mut [f64]) -> QpOutcome {
    let (mut failure, inaccurate) = match sol.status {
        ClarabelStatus::Solved => (None, false),
        ClarabelStatus::AlmostSolved => (None, true),
        ClarabelStatus::PrimalInfeasible | ClarabelStatus::AlmostPrimalInfeasible => {
            (Some(QpFailure::PrimalInfeasible), false)
        }
        ClarabelStatus::DualInfeasible | ClarabelStatus::AlmostDualInfeasible => {
            (Some(QpFailure::DualInfeasible), false)
        }
        ClarabelStatus::MaxIterations => (Some(QpFailure::MaxIterations), false),
        ClarabelStatus::MaxTime => (Some(QpFailure::MaxTime), false),
        _ => (Some(QpFailure::Numerical), false),
    };
    if failure.is_none() {
        if sol.x.iter().chain(&sol.z).all(|v| v.is_finite()) {
            z.copy_from_slice(&sol.x);
            duals.copy_from_slice(&sol.z);
        } else {
            failure = Some(QpFailure::NonFiniteStep);
        }
    }
    QpOutcome { failure, inaccurate, iterations: sol.iterations }
}

/// One form of the QP of a Gauss-Newton SQP iteration, as the RTI solver drives it. Every
/// buffer is allocated at construction; no method allocates.
pub(crate) trait QpBackend: Send {
    /// Which form this is.
    fn form(&self) -> QpForm;
    /// Writes everything that does not depend on the measured state (called in `prepare()`).
    fn build(&mut self, ocp: &Ocp, lin: &Linearization<'_>) -> Result<()>;
    /// Embeds the initial-state step `dx0` and solves.
    fn solve(&mut self, dx0: &[f64]) -> QpOutcome;
    /// The full step of the last successful solve: states `(N + 1) x n`, inputs `N x m`, slacks.
    fn step(&self, lin: &Linearization<'_>, dx0: &[f64], dx: &mut [f64], du: &mut [f64], slacks: &mut [f64]);
    /// The current settings.
    fn settings(&self) -> QpSettings;
    /// Replaces the settings (the offline SQP wants tighter tolerances).
    fn set_settings(&mut self, settings: QpSettings) -> Result<()>;
    /// Number of slack variables.
    fn num_slacks(&self) -> usize;
    /// State components that have a soft bound.
    fn soft_components(&self) -> &[usize];
    /// Duals of the input bounds, `(upper, lower)`, each `N x m` (zero where a bound is infinite).
    fn input_bound_duals(&self, upper: &mut [f64], lower: &mut [f64]);
    /// Duals of the hard state bounds, `(upper, lower)`, each `(N + 1) x n` (stage 0 is zero).
    fn state_bound_duals(&self, upper: &mut [f64], lower: &mut [f64]);
}

/// The QP data of one form, in the fixed patterns Clarabel is built with.
pub(crate) struct ClarabelData<'a> {
    pub p: &'a CscMatrix<f64>,
    /// A `Vec` because Clarabel's `update_q` takes a sized container.
    pub q: &'a Vec<f64>,
    pub a: &'a CscMatrix<f64>,
    pub b: &'a [f64],
    pub cones: &'a [SupportedConeT<f64>],
}

/// Builds the solver from `data` on the first call (so that any equilibration is computed from
/// real data), and afterwards overwrites `P`, `A` and, with `with_q`, `q` in place.
pub(crate) fn load_solver(
    solver: &mut Option<DefaultSolver<f64>>,
    data: ClarabelData<'_>,
    settings: &QpSettings,
    with_q: bool,
) -> Result<()> {
    let setup = |e: &dyn std::fmt::Display| MpcError::QpSetup(e.to_string());
    match solver {
        Some(s) => {
            s.update_P(&data.p.nzval).map_err(|e| setup(&e))?;
            s.update_A(&data.a.nzval).map_err(|e| setup(&e))?;
            if with_q {
                s.update_q(data.q).map_err(|e| setup(&e))?;
            }
        }
        None => {
            *solver = Some(
                DefaultSolver::new(data.p, data.q, data.a, data.b, data.cones, settings.clarabel())
                    .map_err(|e| setup(&e))?,
            );
        }
    }
    Ok(())
}

/// Checks and applies new settings to a built solver; equilibration cannot change once Clarabel
/// has computed its scaling.
pub(crate) fn update_settings(
    solver: Option<&mut DefaultSolver<f64>>,
    current: &mut QpSettings,
    settings: QpSettings,
) -> Result<()> {
    settings.validate()?;
    if let Some(solver) = solver {
        if settings.equilibrate != current.equilibrate {
            return Err(MpcError::from(InvalidSetting::new(
                "qp equilibrate",
                "cannot change once the QP solver is built",
            )));
        }
        solver.update_settings(settings.clarabel()).map_err(|e| MpcError::QpSetup(e.to_string()))?;
    }
    *current = settings;
    Ok(())
}
