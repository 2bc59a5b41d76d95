//! `Adapter`: the online adapter on its own.

use std::sync::Mutex;

use metampc::adapt::{Adapter, AdapterConfig};
use metampc::dynamics::{Dynamics, MechanicalSystem};
use numpy::PyArray1;
use pyo3::prelude::*;

use super::report::{PyAdaptationEvent, PyAdapterStats, PyUpdateReport};
use super::settings::PyAdapterConfig;
use crate::convert::{to_matrix, to_vector, vector};
use crate::errors::adapt_error;
use crate::errors::detach;
use crate::models::{Model, PyDynamics, nominal_and_network};
use crate::nn::PyMlp;

/// The online adapter on its own. It labels each `(x_k, u_k)` with the backward-difference
/// acceleration `(v_{k+1} - v_k) / dt` minus the nominal model's, keeps the samples in a ring
/// buffer, and fine-tunes a copy of `mlp` on the newest `batch_size` of them when an update is
/// due. Use it with your own controller: call `observe(x, u)` after each applied input, and
/// `poll()` to collect new weights (inline updates deliver them from `observe` too).
///
/// Threads: one Adapter serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Adapter, or put a lock around a shared one.
///
/// Arguments:
///     nominal: The nominal model (copied in).
///     mlp: The starting residual network, a float64 `Mlp` mapping `[x; u]` to `len(rows)`
///         residuals (copied in).
///     dt: The control period (s), the spacing of the observations, > 0.
///     config: Settings. Default `AdapterConfig()`.
///     rows: State rows the residual corrects. Default the nominal model's velocity rows.
///
/// Raises:
///     ConfigurationError: If `dt` or a setting is out of its range, or `mlp` does not map
///         `state_dim + input_dim` inputs to `len(rows)` outputs.
///     BadInputError: If `mlp` is a float32 network (the MPC computes in float64; pass
///         `mlp.astype("float64")`).
#[pyclass(module = "metampc._metampc", name = "Adapter")]
pub struct PyAdapter {
    inner: Mutex<Adapter<Model>>,
    n: usize,
    m: usize,
}

impl PyAdapter {
    fn adapter(&mut self) -> &mut Adapter<Model> {
        self.inner.get_mut().unwrap_or_else(|p| p.into_inner())
    }
}

#[pymethods]
impl PyAdapter {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            (
                "__new__",
                "(nominal: Dynamics, mlp: Mlp, dt: float, config: AdapterConfig | None, rows: Sequence[int] | None) -> Adapter",
            ),
            ("observe", "(x: _ArrayLike, u: _ArrayLike) -> AdaptationEvent"),
            ("update_now", "() -> AdaptationEvent"),
            ("poll", "() -> tuple[UpdateReport | None, _F64Array | None]"),
            ("start_episode", "() -> None"),
            ("wait_idle", "() -> None"),
            ("stats", "AdapterStats"),
            ("buffered_samples", "int"),
            ("newest_samples", "(k: int) -> tuple[_F64Array, _F64Array]"),
            ("time", "float"),
            ("config", "AdapterConfig"),
        ]
    }
    #[new]
    #[pyo3(signature = (nominal, mlp, dt, config = None, rows = None))]
    fn new(
        nominal: &Bound<'_, PyDynamics>,
        mlp: &Bound<'_, PyMlp>,
        #[pyo3(from_py_with = crate::convert::real)] dt: f64,
        config: Option<PyAdapterConfig>,
        #[pyo3(from_py_with = crate::convert::counts_or_none)] rows: Option<Vec<usize>>,
    ) -> PyResult<Self> {
        let (model, network) = nominal_and_network(nominal, mlp)?;
        let rows = rows.unwrap_or_else(|| model.velocity_rows().to_vec());
        let (n, m) = (model.state_dim(), model.input_dim());
        let config = config.map_or_else(AdapterConfig::default, |c| c.inner);
        let inner = Adapter::new(model, &rows, &network, config, dt).map_err(adapt_error)?;
        Ok(Self { inner: Mutex::new(inner), n, m })
    }
    /// Records that `u` was applied at the measured state `x`; runs (inline) or starts
    /// (background) an update if one is due. A sample whose label is not finite is dropped.
    ///
    /// Arguments:
    ///     x: Measured state, shape `(state_dim,)`.
    ///     u: Applied input, shape `(input_dim,)`.
    ///
    /// Returns:
    ///     An `AdaptationEvent`: what the adapter did in this step.
    ///
    /// Raises:
    ///     BadInputError: If `x` or `u` has the wrong shape or dtype or is not finite.
    ///     SolverError: If the background worker has died.
    fn observe(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        x: &Bound<'_, PyAny>,
        u: &Bound<'_, PyAny>,
    ) -> PyResult<PyAdaptationEvent> {
        crate::errors::with_mut(slf, |this| -> PyResult<PyAdaptationEvent> {
            let (xv, uv) = (vector(x, "x", Some(this.n))?, vector(u, "u", Some(this.m))?);
            let adapter = this.adapter();
            Ok(detach(py, || adapter.observe(&xv, &uv))?.map_err(adapt_error)?.into())
        })
    }
    /// Runs (inline) or starts (background) an update on the newest samples now, whatever the
    /// schedule; does nothing until `batch_size` samples exist or while the worker is busy.
    ///
    /// Returns:
    ///     An `AdaptationEvent`.
    fn update_now(slf: &Bound<'_, Self>, py: Python<'_>) -> PyResult<PyAdaptationEvent> {
        crate::errors::with_mut(slf, |this| -> PyResult<PyAdaptationEvent> {
            let adapter = this.adapter();
            Ok(detach(py, || adapter.update_now())?.into())
        })
    }
    /// Collects finished background work without waiting (inline updates have nothing pending).
    ///
    /// Returns:
    ///     `(report or None, new weights (num_params,) or None)`: the last finished update and, if
    ///     it was accepted, its weights.
    ///
    /// Raises:
    ///     SolverError: If the background worker has died.
    #[allow(clippy::type_complexity)]
    fn poll<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<(Option<PyUpdateReport>, Option<Bound<'py, PyArray1<f64>>>)> {
        crate::errors::with_mut(slf, |this| -> PyResult<(Option<PyUpdateReport>, Option<Bound<'py, PyArray1<f64>>>)> {
            let (report, weights) = this.adapter().poll().map_err(adapt_error)?;
            let weights = weights.map(|w| w.to_vec());
            Ok((report.map(Into::into), weights.map(|w| to_vector(py, w))))
        })
    }
    /// Forgets the previous sample, so no label spans two episodes; keeps the weights, optimizer
    /// and buffer.
    fn start_episode(slf: &Bound<'_, Self>) -> PyResult<()> {
        crate::errors::map_mut(slf, |this| this.adapter().start_episode())
    }
    /// Blocks until a background update has finished (returns at once inline).
    ///
    /// Raises:
    ///     SolverError: If the background worker has died.
    fn wait_idle(slf: &Bound<'_, Self>, py: Python<'_>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let adapter = this.adapter();
            detach(py, || adapter.wait_idle())?.map_err(adapt_error)
        })
    }
    /// Update counts.
    #[getter]
    fn stats(slf: &Bound<'_, Self>) -> PyResult<PyAdapterStats> {
        crate::errors::map_mut(slf, |this| -> PyAdapterStats { (*this.adapter().stats()).into() })
    }
    /// Samples in the buffer.
    #[getter]
    fn buffered_samples(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_mut(slf, |this| -> usize { this.adapter().buffer().len() })
    }
    /// The newest samples in the buffer, newest last.
    ///
    /// Arguments:
    ///     k: How many; fewer are returned if the buffer holds fewer.
    ///
    /// Returns:
    ///     `(inputs (k, state_dim + input_dim), targets (k, len(rows)))`.
    ///
    /// Raises:
    ///     TypeError: If `k` is not an integer (OverflowError if negative).
    fn newest_samples<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        #[pyo3(from_py_with = crate::convert::count)] k: usize,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        crate::errors::with_mut(slf, |this| -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
            let r = this.adapter().labeler().rows().len();
            let w = this.n + this.m;
            // Never more than the buffer holds, whatever `k` asks for.
            let k = k.min(this.adapter().buffer().len());
            let (mut x, mut y) = (vec![0.0; k * w], vec![0.0; k * r]);
            let got = this.adapter().buffer().newest(k, &mut x, &mut y);
            x.truncate(got * w);
            y.truncate(got * r);
            Ok((to_matrix(py, x, got, w)?, to_matrix(py, y, got, r)?))
        })
    }
    /// Controller time (s): observed steps times the period.
    #[getter]
    fn time(slf: &Bound<'_, Self>) -> PyResult<f64> {
        crate::errors::map_mut(slf, |this| -> f64 { this.adapter().time() })
    }
    /// The settings.
    #[getter]
    fn config(slf: &Bound<'_, Self>) -> PyResult<PyAdapterConfig> {
        crate::errors::map_mut(slf, |this| -> PyAdapterConfig { PyAdapterConfig { inner: *this.adapter().config() } })
    }
}
