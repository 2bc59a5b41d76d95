//! `QpSettings` and `RtiSettings`.

use metampc::mpc::{ClarabelSettings, QpSettings, RtiSettings};
use pyo3::prelude::*;

use super::report::{PyInitialPlan, PyQpForm, PyWarmStart};
use crate::convert::py_bool;
use crate::errors::mpc_error;

py_settings! {
    /// The QP settings only Clarabel reads: its sparse and condensed forms, and the Riccati
    /// path's hand-off to it (the Riccati method itself neither refines nor scales). A value:
    /// its fields are read-only, and `replace(**changes)` returns a checked copy.
    ///
    /// Arguments:
    ///     iterative_refinement: Refine the KKT solves (more accurate, slower). Default False
    ///         (`QpSettings.accurate()` turns it on).
    ///     equilibrate: Ruiz equilibration of the QP data. Default False: Clarabel keeps the
    ///         first QP's scaling across the in-place updates, where it goes stale. Fixed once a
    ///         solver is built.
    ///
    /// Raises:
    ///     TypeError: If a value is not a bool.
    #[derive(Copy, Default)]
    "ClarabelSettings": PyClarabelSettings(ClarabelSettings) {
        default: ClarabelSettings::default(),
        fields {
            /// Iterative refinement of the KKT solves.
            iterative_refinement: bool,
            /// Ruiz equilibration of the QP data, fixed once a solver is built.
            equilibrate: bool,
        }
        repr(s) format!(
            "ClarabelSettings(iterative_refinement={}, equilibrate={})",
            py_bool(s.inner.iterative_refinement),
            py_bool(s.inner.equilibrate)
        );
    }
}

py_settings! {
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
    ///     time_limit: Time limit of one solve (s), > 0, `inf` for none, on every form and across
    ///         the Riccati path's hand-off to Clarabel. Default `inf`.
    ///     clarabel: What only Clarabel reads. Default `ClarabelSettings()`.
    ///
    /// Raises:
    ///     ConfigurationError: If a setting is out of its range.
    #[derive(Copy)]
    "QpSettings": PyQpSettings(QpSettings) {
        default: QpSettings::real_time(),
        validate: |s: &QpSettings| s.validate().map_err(mpc_error),
        fields {
            /// Feasibility and duality-gap tolerance (absolute and relative).
            tolerance: f64,
            /// Interior-point iteration limit.
            max_iterations: u32,
            /// Time limit of one solve in seconds (`inf` for none).
            time_limit: f64,
            /// What only Clarabel reads.
            clarabel: PyClarabelSettings,
        }
        repr(s) format!(
            "QpSettings(tolerance={:e}, max_iterations={}, time_limit={}, clarabel={})",
            s.inner.tolerance,
            s.inner.max_iterations,
            s.inner.time_limit,
            s.clarabel().__repr__()
        );
        /// The stub's types of the members (see `crate::stub`).
        #[classattr]
        fn _stub_types() -> Vec<(&'static str, &'static str)> {
            vec![
                ("real_time", "() -> QpSettings"),
                ("accurate", "() -> QpSettings"),
                ("validate", "() -> None"),
            ]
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
        /// Checks every setting.
        ///
        /// Raises:
        ///     ConfigurationError: If a setting is out of its range.
        fn validate(&self) -> PyResult<()> {
            self.inner.validate().map_err(mpc_error)
        }
    }
}

py_settings! {
    /// Settings of the RTI solver. Unset arguments take the Rust defaults. A value: its fields are
    /// read-only, and `replace(**changes)` returns a checked copy with some of them changed.
    ///
    /// Arguments:
    ///     qp: Settings of the real-time QP of each control step. Default `QpSettings.real_time()`.
    ///     offline_qp: Settings of the QPs of `RtiSolver.solve`. Default `QpSettings.accurate()`
    ///         with the `clarabel.equilibrate` of `qp` (one Clarabel solver serves both).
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
    ///         `clarabel.equilibrate`.
    #[derive(Copy, Default)]
    "RtiSettings": PyRtiSettings(RtiSettings) {
        default: RtiSettings::default(),
        validate: |s: &RtiSettings| s.validate().map_err(mpc_error),
        // One Clarabel solver serves both QPs: equilibration set on one applies to both.
        finish(inner) {
            if offline_qp.is_none() {
                inner.offline_qp.clarabel.equilibrate = inner.qp.clarabel.equilibrate;
            }
        }
        fields {
            /// Settings of the real-time QPs.
            qp: PyQpSettings,
            /// Settings of the QPs of `solve`.
            offline_qp: PyQpSettings,
            /// Warm-start policy between control steps.
            warm_start: PyWarmStart,
            /// How the first plan of an episode is built.
            initial_plan: PyInitialPlan,
            /// How the QP is posed.
            qp_form: PyQpForm,
            /// Step tolerance of `solve`.
            sqp_tolerance: f64,
            /// Iteration limit of `solve`.
            sqp_max_iterations: usize,
            /// Compute budget of one control step (s); `inf` for none.
            step_budget: f64,
        }
        repr(s) format!(
            "RtiSettings(qp={}, offline_qp={}, warm_start=WarmStart.{}, initial_plan=InitialPlan.{}, \
             qp_form=QpForm.{}, sqp_tolerance={:e}, sqp_max_iterations={}, step_budget={})",
            s.qp().__repr__(),
            s.offline_qp().__repr__(),
            s.warm_start().name(),
            s.initial_plan().name(),
            s.qp_form().name(),
            s.inner.sqp_tolerance,
            s.inner.sqp_max_iterations,
            s.inner.step_budget
        );
        /// The stub's types of the members (see `crate::stub`).
        #[classattr]
        fn _stub_types() -> Vec<(&'static str, &'static str)> {
            vec![
                ("validate", "() -> None"),
            ]
        }
        /// Checks every setting.
        ///
        /// Raises:
        ///     ConfigurationError: If a setting is out of its range.
        fn validate(&self) -> PyResult<()> {
            self.inner.validate().map_err(mpc_error)
        }
    }
}
