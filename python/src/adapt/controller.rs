//! `AdaptiveController` in the paper's three variants (`Variant`).

// Enum members are named in Python's UPPER_CASE style.
#![allow(non_camel_case_types, clippy::upper_case_acronyms)]

use std::sync::Mutex;

use metampc::adapt::{AdapterConfig, AdaptiveController, ControllerSettings, Variant};
use numpy::PyArray1;
use pyo3::prelude::*;

use super::report::{PyAdapterStats, PyControlReport};
use super::settings::PyAdapterConfig;
use crate::convert::{to_matrix, to_vector, vector};
use crate::errors::adapt_error;
use crate::errors::detach;
use crate::models::{Model, PyDynamics, nominal_and_network};
use crate::mpc::{PyOcp, PyRtiSettings};
use crate::nn::PyMlp;

mirror_enum! {
    /// The three controllers the paper compares.
    "Variant": PyVariant <=> Variant {
        /// Nominal MPC: no residual, no adaptation.
        NOMINAL = Nominal,
        /// Nominal plus a freshly initialized MLP, fine-tuned online.
        MLP = Mlp,
        /// Nominal plus the meta-learned MLP, fine-tuned online (the method).
        META_MLP = MetaMlp,
    }
}

/// The adaptive MPC of the paper: an RTI solver over `nominal + MLP residual` and an adapter
/// that keeps the residual up to date. Each `step(x)` picks up new weights, solves, and feeds
/// the adapter; the GIL is released throughout.
///
/// Threads: one AdaptiveController serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own AdaptiveController, or put a lock around a shared one.
///
/// Arguments:
///     variant: `Variant.NOMINAL` (the network is ignored and nothing adapts), `MLP` (give a
///         fresh `Mlp`) or `META_MLP` (give the meta-learned one).
///     ocp: The problem (copied in).
///     nominal: The nominal model (copied in).
///     mlp: The starting residual network, a float64 `Mlp` mapping `[x; u]` to the nominal
///         model's velocity rows (copied in).
///     adapter: Adapter settings. Default `AdapterConfig()`.
///     settings: Solver settings. Default `RtiSettings()`.
///     control_period: Time between steps (s), > 0; the adapter's labels and schedule use it.
///         Default 0.02.
///     nominal_fallback: When a learned variant's step gives no QP solution, solve the same
///         step on the nominal model from a plan held at `x`, and stay on it until new weights
///         arrive (`last_report.model` and `.learned_failure` say so). Default True.
///
/// Raises:
///     ConfigurationError: If `control_period` or a setting is out of its range, or `mlp` or
///         `nominal` does not fit the problem.
///     SolverError: If the QP solver refuses the problem data.
///     BadInputError: If `mlp` is a float32 network (the MPC computes in float64; pass
///         `mlp.astype("float64")`).
#[pyclass(module = "metampc._metampc", name = "AdaptiveController")]
pub struct PyAdaptiveController {
    inner: Mutex<AdaptiveController<Model>>,
    n: usize,
    m: usize,
    horizon: usize,
    last: Option<PyControlReport>,
}

impl PyAdaptiveController {
    fn controller(&mut self) -> &mut AdaptiveController<Model> {
        self.inner.get_mut().unwrap_or_else(|p| p.into_inner())
    }
}

#[pymethods]
impl PyAdaptiveController {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            (
                "__new__",
                "(variant: Variant, ocp: Ocp, nominal: Dynamics, mlp: Mlp, adapter: AdapterConfig | None, settings: RtiSettings | None, control_period: float, nominal_fallback: bool) -> AdaptiveController",
            ),
            ("start_episode", "(x0: _ArrayLike, u_guess: _ArrayLike) -> None"),
            ("step", "(x: _ArrayLike, out: _F64Array | None) -> _F64Array"),
            ("last_report", "ControlReport | None"),
            ("variant", "Variant"),
            ("set_reference", "(x_ref: _ArrayLike, u_ref: _ArrayLike | None) -> None"),
            ("predicted_states", "_F64Array"),
            ("predicted_inputs", "_F64Array"),
            ("weights", "_F64Array"),
            ("mlp", "Mlp"),
            ("adapter_stats", "AdapterStats | None"),
            ("wait_idle", "() -> None"),
            ("stop_adaptation", "() -> None"),
        ]
    }
    #[new]
    #[pyo3(signature = (variant, ocp, nominal, mlp, adapter = None, settings = None, control_period = 0.02,
        nominal_fallback = true))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        variant: PyVariant,
        ocp: &PyOcp,
        nominal: &Bound<'_, PyDynamics>,
        mlp: &Bound<'_, PyMlp>,
        adapter: Option<PyAdapterConfig>,
        settings: Option<PyRtiSettings>,
        #[pyo3(from_py_with = crate::convert::real)] control_period: f64,
        nominal_fallback: bool,
    ) -> PyResult<Self> {
        let (nominal, network) = nominal_and_network(nominal, mlp)?;
        let settings = ControllerSettings {
            adapter: adapter.map_or_else(AdapterConfig::default, |c| c.inner),
            rti: settings.unwrap_or_default().inner,
            control_period,
            nominal_fallback,
        };
        let inner = AdaptiveController::new(variant.into(), ocp.inner.clone(), nominal, network, settings)
            .map_err(adapt_error)?;
        let (n, m, horizon) = (ocp.inner.state_dim(), ocp.inner.input_dim(), ocp.inner.horizon());
        Ok(Self { inner: Mutex::new(inner), n, m, horizon, last: None })
    }
    /// Starts an episode from `x0`: the plan is initialized as the settings' `initial_plan`
    /// says (by default `x0` at every stage), and the adapter forgets its previous sample
    /// (weights, optimizer and buffer persist).
    ///
    /// Arguments:
    ///     x0: Initial state, shape `(state_dim,)`.
    ///     u_guess: The input guess of the initial plan, shape `(input_dim,)` (e.g. the hover
    ///         thrust).
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
    fn start_episode(slf: &Bound<'_, Self>, x0: &Bound<'_, PyAny>, u_guess: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let (x, u) = (vector(x0, "x0", Some(this.n))?, vector(u_guess, "u_guess", Some(this.m))?);
            this.controller().start_episode(&x, &u).map_err(adapt_error)
        })
    }
    /// One control step: picks up new weights, solves the MPC from `x`, feeds the adapter. A QP
    /// failure is not an error: the step falls back and `last_report` says so.
    ///
    /// Arguments:
    ///     x: Measured state, shape `(state_dim,)`.
    ///     out: Optional float64 array `(input_dim,)` to write the input into (no allocation).
    ///
    /// Returns:
    ///     The input to apply, shape `(input_dim,)` (`out` itself if given).
    ///
    /// Raises:
    ///     BadInputError: If `x` or `out` has the wrong shape or dtype, or `x` is not finite.
    ///     SolverError: If the background worker has died (see `stop_adaptation`).
    #[pyo3(signature = (x, out = None))]
    fn step<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<Bound<'py, PyArray1<f64>>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyArray1<f64>>> {
            let (n, m) = (this.n, this.m);
            let controller = this.controller();
            let step = |x: &[f64], u: &mut [f64]| detach(py, || controller.step(x, u))?.map_err(adapt_error);
            let (array, report) = crate::convert::input_step(py, (x, "x", n), out, m, step)?;
            this.last = Some(PyControlReport {
                mpc: report.mpc.into(),
                adaptation: report.adaptation.into(),
                model: report.model.into(),
                learned_failure: report.learned_failure.map(Into::into),
            });
            Ok(array)
        })
    }
    /// Report of the last step.
    #[getter]
    fn last_report(slf: &Bound<'_, Self>) -> PyResult<Option<PyControlReport>> {
        crate::errors::map_ref(slf, |this| -> Option<PyControlReport> { this.last })
    }
    /// The variant.
    #[getter]
    fn variant(slf: &Bound<'_, Self>) -> PyResult<PyVariant> {
        crate::errors::with_mut(slf, |this| Ok(this.controller().variant().into()))
    }
    /// Sets the references the cost tracks, used from the next step.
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
        crate::errors::with_mut(slf, |this| {
            let (n, m, h) = (this.n, this.m, this.horizon);
            crate::mpc::set_references(this.controller().solver_mut(), (n, m, h), x_ref, u_ref)
        })
    }
    /// Predicted states of the last plan (N+1, n).
    #[getter]
    fn predicted_states<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyAny>> {
            let (n, h) = (this.n, this.horizon);
            let data = this.controller().solver().predicted_states().to_vec();
            to_matrix(py, data, h + 1, n)
        })
    }
    /// Inputs of the last plan (N, m).
    #[getter]
    fn predicted_inputs<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyAny>> {
            let (m, h) = (this.m, this.horizon);
            let data = this.controller().solver().predicted_inputs().to_vec();
            to_matrix(py, data, h, m)
        })
    }
    /// The residual network's current weights (what the MPC uses).
    #[getter]
    fn weights<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::errors::map_mut(slf, |this| -> Bound<'py, PyArray1<f64>> {
            to_vector(py, this.controller().solver().dynamics().mlp().params().to_vec())
        })
    }
    /// The residual network as the MPC uses it (a copy).
    #[getter]
    fn mlp(slf: &Bound<'_, Self>) -> PyResult<PyMlp> {
        crate::errors::map_mut(slf, |this| -> PyMlp {
            PyMlp::wrap(this.controller().solver().dynamics().mlp().clone())
        })
    }
    /// Update counts (`None` for the nominal variant).
    #[getter]
    fn adapter_stats(slf: &Bound<'_, Self>) -> PyResult<Option<PyAdapterStats>> {
        crate::errors::map_mut(slf, |this| -> Option<PyAdapterStats> {
            this.controller().adapter().map(|a| (*a.stats()).into())
        })
    }
    /// Blocks until a background update has finished (returns at once inline).
    ///
    /// Raises:
    ///     SolverError: If the background worker has died.
    fn wait_idle(slf: &Bound<'_, Self>, py: Python<'_>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let controller = this.controller();
            match controller.adapter() {
                Some(a) => detach(py, || a.wait_idle())?.map_err(adapt_error),
                None => Ok(()),
            }
        })
    }
    /// Ends online adaptation: the controller goes on with the weights it has (what to do after
    /// a `SolverError` from a dead background worker).
    fn stop_adaptation(slf: &Bound<'_, Self>) -> PyResult<()> {
        crate::errors::map_mut(slf, |this| this.controller().stop_adaptation())
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::errors::map_mut(slf, |this| -> String {
            format!("AdaptiveController(variant={}, n={}, m={})", this.controller().variant().name(), this.n, this.m)
        })
    }
}
