//! The optimizers `Adam` and `Sgd`, and `AdamConfig`, the settings of the adapter's Adam.

use metampc::nn::{Adam, AdamConfig, Optimizer, Sgd, SgdConfig};
use numpy::{PyArray1, PyArrayMethods, PyReadwriteArray1};
use pyo3::prelude::*;

use super::network::PyMlp;
use crate::convert::{to_vector, vector};
use crate::errors::{bad_input, nn_error};

/// Runs `f` with the Rust optimizer behind a Python `Adam` or `Sgd`.
pub(crate) fn with_optimizer<T>(
    optimizer: &Bound<'_, PyAny>,
    f: impl FnOnce(&mut (dyn Optimizer + Send)) -> PyResult<T>,
) -> PyResult<T> {
    if let Ok(adam) = optimizer.cast::<PyAdam>() {
        return f(&mut crate::errors::exclusive(adam)?.inner);
    }
    if let Ok(sgd) = optimizer.cast::<PySgd>() {
        return f(&mut crate::errors::exclusive(sgd)?.inner);
    }
    Err(bad_input(format!("optimizer: expected Adam or Sgd, got {}", optimizer.get_type().name()?)))
}

/// One optimizer step on an `Mlp` (in place) or a writable float64 vector (in place).
fn step_target(optimizer: &mut dyn Optimizer, target: &Bound<'_, PyAny>, grads: &Bound<'_, PyAny>) -> PyResult<()> {
    if let Ok(mlp) = target.cast::<PyMlp>() {
        let mut mlp = crate::errors::exclusive(mlp)?;
        let g = vector(grads, "grads", Some(mlp.inner.architecture().num_params()))?;
        return optimizer.step(mlp.inner.params_mut(), &g).map_err(nn_error);
    }
    let array = target
        .cast::<PyArray1<f64>>()
        .map_err(|_| bad_input("params: expected an Mlp or a 1-D float64 numpy array"))?;
    let mut rw: PyReadwriteArray1<'_, f64> =
        array.try_readwrite().map_err(|e| bad_input(format!("params: not writable ({e})")))?;
    let params = rw.as_slice_mut().map_err(|_| bad_input("params: must be contiguous"))?;
    let g = vector(grads, "grads", Some(params.len()))?;
    optimizer.step(params, &g).map_err(nn_error)
}

py_settings! {
    /// Settings of Adam with torch's semantics, for the adapter's fine-tuning. Unset arguments take
    /// torch's defaults.
    ///
    /// Arguments:
    ///     lr: Learning rate, >= 0. Default 1e-3.
    ///     betas: Decays of the first and second moment, each in [0, 1). Default (0.9, 0.999).
    ///     eps: Added to the denominator, > 0. Default 1e-8.
    ///     weight_decay: L2 penalty, >= 0. Default 0.
    ///     decoupled_weight_decay: Decay the weights directly (AdamW). Default False.
    ///
    /// Raises:
    ///     ConfigurationError: If a setting is out of its range.
    #[derive(Copy)]
    "AdamConfig": PyAdamConfig(AdamConfig) {
        default: AdamConfig::default(),
        validate: |s: &AdamConfig| s.validate().map_err(nn_error),
        fields {
            /// Learning rate.
            lr: f64,
            /// Decays of the two moments.
            betas: (f64, f64) [
                |s: &AdamConfig| (s.beta1, s.beta2),
                |s: &mut AdamConfig, (beta1, beta2)| (s.beta1, s.beta2) = (beta1, beta2)
            ],
            /// Added to the denominator for stability.
            eps: f64,
            /// Weight decay (L2 in the gradient, or decoupled as in AdamW).
            weight_decay: f64,
            /// Decoupled weight decay (`torch.optim.AdamW`).
            decoupled_weight_decay: bool,
        }
        repr(s) {
            let c = &s.inner;
            format!("AdamConfig(lr={:e}, betas=({}, {}), eps={:e}, weight_decay={})", c.lr, c.beta1, c.beta2, c.eps, c.weight_decay)
        };
    }
}

/// Adam with the exact semantics of `torch.optim.Adam` (and of `AdamW` with
/// `decoupled_weight_decay=True`): same update, same bias correction, same results to rounding.
///
/// Threads: one Adam serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Adam, or put a lock around a shared one.
///
/// Arguments:
///     lr: Learning rate, >= 0. Default 1e-3.
///     betas: Decays of the first and second moment, each in [0, 1). Default (0.9, 0.999).
///     eps: Added to the denominator, > 0. Default 1e-8.
///     weight_decay: L2 penalty, >= 0. Default 0.
///     decoupled_weight_decay: Decay the weights directly (AdamW) instead of adding to the
///         gradient. Default False.
///
/// Raises:
///     ConfigurationError: If a setting is out of its range.
#[pyclass(module = "metampc._metampc", name = "Adam")]
pub struct PyAdam {
    pub(crate) inner: Adam,
}

#[pymethods]
impl PyAdam {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            (
                "__new__",
                "(lr: float, betas: tuple[float, float], eps: float, weight_decay: float, decoupled_weight_decay: bool) -> Adam",
            ),
            ("step", "(params: Mlp | _F64Array, grads: _ArrayLike) -> None"),
            ("reset", "() -> None"),
            ("steps", "int"),
            ("lr", "mut float"),
            ("moments", "() -> tuple[_F64Array, _F64Array]"),
        ]
    }
    #[new]
    #[pyo3(signature = (lr = 1e-3, betas = (0.9, 0.999), eps = 1e-8, weight_decay = 0.0, decoupled_weight_decay = false))]
    fn new(
        #[pyo3(from_py_with = crate::convert::real)] lr: f64,
        #[pyo3(from_py_with = crate::convert::arg::<(f64, f64)>)] betas: (f64, f64),
        #[pyo3(from_py_with = crate::convert::real)] eps: f64,
        #[pyo3(from_py_with = crate::convert::real)] weight_decay: f64,
        decoupled_weight_decay: bool,
    ) -> PyResult<Self> {
        let (beta1, beta2) = betas;
        let config = AdamConfig { lr, beta1, beta2, eps, weight_decay, decoupled_weight_decay };
        Ok(Self { inner: Adam::new(config).map_err(nn_error)? })
    }
    /// One Adam step, in place. A non-finite gradient is refused and nothing changes (weights,
    /// moments and step count).
    ///
    /// Arguments:
    ///     params: An `Mlp`, or a writable contiguous 1-D float64 array.
    ///     grads: The gradient, float64 of the length of `params`.
    ///
    /// Raises:
    ///     BadInputError: If `grads` has the wrong length or dtype or is not finite, `params` is
    ///         not writable, or the length differs from the previous step's.
    fn step(slf: &Bound<'_, Self>, params: &Bound<'_, PyAny>, grads: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> { step_target(&mut this.inner, params, grads) })
    }
    /// Forgets the moments and the step count.
    fn reset(slf: &Bound<'_, Self>) -> PyResult<()> {
        crate::errors::map_mut(slf, |this| this.inner.reset())
    }
    /// Steps taken since construction or reset.
    #[getter]
    fn steps(slf: &Bound<'_, Self>) -> PyResult<u64> {
        crate::errors::map_ref(slf, |this| -> u64 { this.inner.steps() })
    }
    /// Learning rate.
    #[getter]
    fn get_lr(slf: &Bound<'_, Self>) -> PyResult<f64> {
        crate::errors::map_ref(slf, |this| -> f64 { this.inner.learning_rate() })
    }
    #[setter]
    fn set_lr(slf: &Bound<'_, Self>, #[pyo3(from_py_with = crate::convert::real)] lr: f64) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> { this.inner.set_learning_rate(lr).map_err(nn_error) })
    }
    /// The moment estimates, as torch's `state["exp_avg"]` and `state["exp_avg_sq"]`.
    ///
    /// Returns:
    ///     `(exp_avg, exp_avg_sq)`, copies of the length of the parameters (empty before the first
    ///     step).
    fn moments<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<crate::convert::VectorPair<'py>> {
        crate::errors::map_ref(slf, |this| -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
            let (m, v) = this.inner.moments();
            (to_vector(py, m.to_vec()), to_vector(py, v.to_vec()))
        })
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::errors::map_ref(slf, |this| -> String {
            let c = this.inner.config();
            format!(
                "Adam(lr={}, betas=({}, {}), eps={}, weight_decay={})",
                c.lr, c.beta1, c.beta2, c.eps, c.weight_decay
            )
        })
    }
}

/// Stochastic gradient descent with the exact semantics of `torch.optim.SGD`.
///
/// Threads: one Sgd serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Sgd, or put a lock around a shared one.
///
/// Arguments:
///     lr: Learning rate, >= 0. Default 1e-3.
///     momentum: Momentum factor, >= 0. Default 0.
///     dampening: Dampening of the momentum, >= 0. Default 0.
///     weight_decay: L2 penalty, >= 0. Default 0.
///     nesterov: Nesterov momentum (needs momentum > 0 and dampening 0). Default False.
///
/// Raises:
///     ConfigurationError: If a setting is out of its range.
#[pyclass(module = "metampc._metampc", name = "Sgd")]
pub struct PySgd {
    pub(crate) inner: Sgd,
}

#[pymethods]
impl PySgd {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            ("__new__", "(lr: float, momentum: float, dampening: float, weight_decay: float, nesterov: bool) -> Sgd"),
            ("step", "(params: Mlp | _F64Array, grads: _ArrayLike) -> None"),
            ("reset", "() -> None"),
            ("lr", "mut float"),
        ]
    }
    #[new]
    #[pyo3(signature = (lr = 1e-3, momentum = 0.0, dampening = 0.0, weight_decay = 0.0, nesterov = false))]
    fn new(
        #[pyo3(from_py_with = crate::convert::real)] lr: f64,
        #[pyo3(from_py_with = crate::convert::real)] momentum: f64,
        #[pyo3(from_py_with = crate::convert::real)] dampening: f64,
        #[pyo3(from_py_with = crate::convert::real)] weight_decay: f64,
        nesterov: bool,
    ) -> PyResult<Self> {
        let config = SgdConfig { lr, momentum, dampening, weight_decay, nesterov };
        Ok(Self { inner: Sgd::new(config).map_err(nn_error)? })
    }
    /// One SGD step, in place. A non-finite gradient is refused and nothing changes.
    ///
    /// Arguments:
    ///     params: An `Mlp`, or a writable contiguous 1-D float64 array.
    ///     grads: The gradient, float64 of the length of `params`.
    ///
    /// Raises:
    ///     BadInputError: If `grads` has the wrong length or dtype or is not finite, or `params`
    ///         is not writable.
    fn step(slf: &Bound<'_, Self>, params: &Bound<'_, PyAny>, grads: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> { step_target(&mut this.inner, params, grads) })
    }
    /// Forgets the momentum buffer.
    fn reset(slf: &Bound<'_, Self>) -> PyResult<()> {
        crate::errors::map_mut(slf, |this| this.inner.reset())
    }
    /// Learning rate.
    #[getter]
    fn get_lr(slf: &Bound<'_, Self>) -> PyResult<f64> {
        crate::errors::map_ref(slf, |this| -> f64 { this.inner.learning_rate() })
    }
    #[setter]
    fn set_lr(slf: &Bound<'_, Self>, #[pyo3(from_py_with = crate::convert::real)] lr: f64) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> { this.inner.set_learning_rate(lr).map_err(nn_error) })
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::errors::map_ref(slf, |this| -> String {
            let c = this.inner.config();
            format!("Sgd(lr={}, momentum={}, nesterov={})", c.lr, c.momentum, c.nesterov)
        })
    }
}
