//! The optimizers `Adam` and `Sgd`, and `AdamConfig`, the settings of the adapter's Adam.

use metampc::nn::{Adam, AdamConfig, Dtype, Optimizer, Sgd, SgdConfig};
use numpy::{PyArray1, PyArrayMethods, PyReadwriteArray1};
use pyo3::prelude::*;

use super::dtype::{ByDtype, Family, NetReal, claim, dispatch};
use super::network::PyMlp;
use crate::convert::{Float, to_vector, vector_of};
use crate::errors::{bad_input, nn_error};

/// An optimizer family of the core (`Adam<T>`, `Sgd<T>`) and its settings.
pub(crate) trait OptimizerFamily: Family {
    type Config: Copy;
    /// The class's name, for errors.
    const NAME: &'static str;
    fn make<T: NetReal>(config: Self::Config) -> PyResult<Self::Of<T>>;
    fn as_optimizer<T: NetReal>(value: &mut Self::Of<T>) -> &mut (dyn Optimizer<T> + Send);
    fn lr(config: &Self::Config) -> f64;
    fn with_lr(config: Self::Config, lr: f64) -> Self::Config;
    fn validate(config: &Self::Config) -> PyResult<()>;
}

/// The family `$family` of `$optimizer<T>`, set by `$config`.
macro_rules! optimizer_family {
    ($family:ident, $optimizer:ident, $config:ty) => {
        pub(crate) struct $family;

        impl Family for $family {
            type Of<T: Float> = $optimizer<T>;
        }

        impl OptimizerFamily for $family {
            type Config = $config;
            const NAME: &'static str = stringify!($optimizer);
            fn make<T: NetReal>(config: $config) -> PyResult<$optimizer<T>> {
                $optimizer::new(config).map_err(nn_error)
            }
            fn as_optimizer<T: NetReal>(value: &mut $optimizer<T>) -> &mut (dyn Optimizer<T> + Send) {
                value
            }
            fn lr(config: &$config) -> f64 {
                config.lr
            }
            fn with_lr(config: $config, lr: f64) -> $config {
                let mut config = config;
                config.lr = lr;
                config
            }
            fn validate(config: &$config) -> PyResult<()> {
                config.validate().map_err(nn_error)
            }
        }
    };
}

optimizer_family!(Adams, Adam, AdamConfig);
optimizer_family!(Sgds, Sgd, SgdConfig);

/// The settings of an `Adam` or `Sgd` and its state, made by the first step in the dtype of
/// what it steps and dropped by `reset`.
pub(crate) struct Lazy<F: OptimizerFamily> {
    config: F::Config,
    state: Option<ByDtype<F>>,
}

impl<F: OptimizerFamily> Lazy<F> {
    fn new(config: F::Config) -> PyResult<Self> {
        F::validate(&config)?;
        Ok(Self { config, state: None })
    }

    /// The Rust optimizer in `T`, made if there is none yet.
    fn optimizer<T: NetReal>(&mut self) -> PyResult<&mut (dyn Optimizer<T> + Send)> {
        let config = self.config;
        let what = format!("this {}'s state", F::NAME);
        let fix = |_: Dtype| {
            "call reset() before stepping a network or array of the other dtype, or use one optimizer per dtype".into()
        };
        Ok(F::as_optimizer(claim::<T, F>(&mut self.state, || F::make::<T>(config), &what, fix)?))
    }

    fn reset(&mut self) {
        self.state = None;
    }

    fn lr(&self) -> f64 {
        F::lr(&self.config)
    }

    /// The learning rate of the settings, and of the state if there is one.
    fn set_lr(&mut self, lr: f64) -> PyResult<()> {
        let config = F::with_lr(self.config, lr);
        F::validate(&config)?;
        if let Some(state) = &mut self.state {
            dispatch!(state, o => F::as_optimizer(o).set_learning_rate(lr).map_err(nn_error))?;
        }
        self.config = config;
        Ok(())
    }
}

/// Runs `f` with the Rust optimizer in `T` behind a Python `Adam` or `Sgd`.
pub(crate) fn with_optimizer<T: NetReal, R>(
    optimizer: &Bound<'_, PyAny>,
    f: impl FnOnce(&mut (dyn Optimizer<T> + Send)) -> PyResult<R>,
) -> PyResult<R> {
    if let Ok(adam) = optimizer.cast::<PyAdam>() {
        return f(crate::errors::exclusive(adam)?.inner.optimizer::<T>()?);
    }
    if let Ok(sgd) = optimizer.cast::<PySgd>() {
        return f(crate::errors::exclusive(sgd)?.inner.optimizer::<T>()?);
    }
    Err(bad_input(format!("optimizer: expected Adam or Sgd, got {}", optimizer.get_type().name()?)))
}

/// One optimizer step on an `Mlp` (in place) or a writable float32 or float64 vector (in place),
/// the gradient in the same dtype.
fn step_target<F: OptimizerFamily>(
    optimizer: &mut Lazy<F>,
    target: &Bound<'_, PyAny>,
    grads: &Bound<'_, PyAny>,
) -> PyResult<()> {
    if let Ok(mlp) = target.cast::<PyMlp>() {
        let mut mlp = crate::errors::exclusive(mlp)?;
        return dispatch!(&mut mlp.net, t => step_params(optimizer, t.mlp.params_mut(), grads));
    }
    if let Ok(array) = target.cast::<PyArray1<f64>>() {
        return step_array(optimizer, array, grads);
    }
    if let Ok(array) = target.cast::<PyArray1<f32>>() {
        return step_array(optimizer, array, grads);
    }
    Err(bad_input("params: expected an Mlp or a 1-D float32 or float64 numpy array"))
}

fn step_array<T: NetReal, F: OptimizerFamily>(
    optimizer: &mut Lazy<F>,
    array: &Bound<'_, PyArray1<T>>,
    grads: &Bound<'_, PyAny>,
) -> PyResult<()> {
    let mut rw: PyReadwriteArray1<'_, T> =
        array.try_readwrite().map_err(|e| bad_input(format!("params: not writable ({e})")))?;
    let params = rw.as_slice_mut().map_err(|_| bad_input("params: must be contiguous"))?;
    step_params(optimizer, params, grads)
}

fn step_params<T: NetReal, F: OptimizerFamily>(
    optimizer: &mut Lazy<F>,
    params: &mut [T],
    grads: &Bound<'_, PyAny>,
) -> PyResult<()> {
    let g = vector_of::<T>(grads, "grads", Some(params.len()))?;
    optimizer.optimizer::<T>()?.step(params, &g).map_err(nn_error)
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

/// An optimizer class over `Lazy<$family>`: its docs (the summary, the rules every optimizer
/// shares, then the arguments) and the methods every optimizer has (`step`, `reset`, `lr`),
/// with the class's own (`$extra`). `$forgets` ends the docs of `reset`; `$differs` says what
/// a later step may not change.
macro_rules! optimizer_class {
    (
        $(#[doc = $summary:literal])*
        $name:literal: $py:ident($family:ident) {
            arguments { $(#[doc = $args:literal])* }
            reset forgets $forgets:literal,
            step refuses $differs:literal,
            stub [$($stub:expr),* $(,)?]
            $($extra:tt)*
        }
    ) => {
        $(#[doc = $summary])*
        ///
        #[doc = concat!(" Threads: one ", $name, " serves one thread at a time. Its long calls release the GIL, so")]
        /// another thread calling it, or reading it, while such a call runs gets
        #[doc = concat!(" `ConcurrentUseError`; give each thread its own ", $name, ", or put a lock around a shared one.")]
        ///
        /// Dtype: the state is made by the first step, in the dtype of the network or array stepped
        /// (float32 state for a float32 network, as torch's); stepping the other dtype needs
        /// `reset()` first.
        ///
        /// Arguments:
        $(#[doc = $args])*
        ///
        /// Raises:
        ///     ConfigurationError: If a setting is out of its range.
        #[pyclass(module = "metampc._metampc", name = $name)]
        pub struct $py {
            inner: Lazy<$family>,
        }

        #[pymethods]
        impl $py {
            /// The stub's types of the members (see `crate::stub`).
            #[classattr]
            fn _stub_types() -> Vec<(&'static str, &'static str)> {
                vec![
                    ("step", "(params: Mlp | _FloatArray, grads: _ArrayLike) -> None"),
                    ("reset", "() -> None"),
                    ("lr", "mut float"),
                    $($stub),*
                ]
            }
            #[doc = concat!(" One ", $name, " step, in place. A non-finite gradient is refused and nothing changes.")]
            ///
            /// Arguments:
            ///     params: An `Mlp`, or a writable contiguous 1-D float32 or float64 array. The first
            ///         step (after construction or `reset`) sets the dtype of the state; later steps
            ///         take that dtype only.
            ///     grads: The gradient, of the length and dtype of `params`.
            ///
            /// Raises:
            ///     BadInputError: If `grads` has the wrong length or dtype or is not finite, `params` is
            #[doc = concat!("         not writable, or ", $differs, " differs from the previous step's.")]
            fn step(slf: &Bound<'_, Self>, params: &Bound<'_, PyAny>, grads: &Bound<'_, PyAny>) -> PyResult<()> {
                crate::errors::with_mut(slf, |this| -> PyResult<()> { step_target(&mut this.inner, params, grads) })
            }
            #[doc = concat!(" Forgets ", $forgets, ".")]
            fn reset(slf: &Bound<'_, Self>) -> PyResult<()> {
                crate::errors::map_mut(slf, |this| this.inner.reset())
            }
            /// Learning rate.
            #[getter]
            fn get_lr(slf: &Bound<'_, Self>) -> PyResult<f64> {
                crate::errors::map_ref(slf, |this| -> f64 { this.inner.lr() })
            }
            #[setter]
            fn set_lr(slf: &Bound<'_, Self>, #[pyo3(from_py_with = crate::convert::real)] lr: f64) -> PyResult<()> {
                crate::errors::with_mut(slf, |this| -> PyResult<()> { this.inner.set_lr(lr) })
            }
            $($extra)*
        }
    };
}

optimizer_class! {
    /// Adam with the exact semantics of `torch.optim.Adam` (and of `AdamW` with
    /// `decoupled_weight_decay=True`): same update, same bias correction, same results to rounding.
    "Adam": PyAdam(Adams) {
        arguments {
            ///     lr: Learning rate, >= 0. Default 1e-3.
            ///     betas: Decays of the first and second moment, each in [0, 1). Default (0.9, 0.999).
            ///     eps: Added to the denominator, > 0. Default 1e-8.
            ///     weight_decay: L2 penalty, >= 0. Default 0.
            ///     decoupled_weight_decay: Decay the weights directly (AdamW) instead of adding to the
            ///         gradient. Default False.
        }
        reset forgets "the moments, the step count and their dtype",
        step refuses "the length or dtype",
        stub [
            (
                "__new__",
                "(lr: float, betas: tuple[float, float], eps: float, weight_decay: float, decoupled_weight_decay: bool) -> Adam",
            ),
            ("steps", "int"),
            ("moments", "() -> tuple[_FloatArray, _FloatArray]"),
        ]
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
            Ok(Self { inner: Lazy::new(config)? })
        }
        /// Steps taken since construction or reset.
        #[getter]
        fn steps(slf: &Bound<'_, Self>) -> PyResult<u64> {
            crate::errors::map_ref(slf, |this| -> u64 {
                this.inner.state.as_ref().map_or(0, |s| dispatch!(s, a => a.steps()))
            })
        }
        /// The moment estimates, as torch's `state["exp_avg"]` and `state["exp_avg_sq"]`.
        ///
        /// Returns:
        ///     `(exp_avg, exp_avg_sq)`, copies of the length of the parameters in the dtype of what
        ///     was stepped (empty float64 arrays before the first step).
        fn moments<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
            crate::errors::map_ref(slf, |this| -> (Bound<'py, PyAny>, Bound<'py, PyAny>) {
                let pair = |m: Bound<'py, PyAny>, v: Bound<'py, PyAny>| (m, v);
                match &this.inner.state {
                    Some(s) => dispatch!(s, a => {
                        let (m, v) = a.moments();
                        pair(to_vector(py, m.to_vec()).into_any(), to_vector(py, v.to_vec()).into_any())
                    }),
                    None => pair(to_vector::<f64>(py, vec![]).into_any(), to_vector::<f64>(py, vec![]).into_any()),
                }
            })
        }
        fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
            crate::errors::map_ref(slf, |this| -> String {
                let c = &this.inner.config;
                format!(
                    "Adam(lr={}, betas=({}, {}), eps={}, weight_decay={})",
                    c.lr, c.beta1, c.beta2, c.eps, c.weight_decay
                )
            })
        }
    }
}

optimizer_class! {
    /// Stochastic gradient descent with the exact semantics of `torch.optim.SGD`.
    "Sgd": PySgd(Sgds) {
        arguments {
            ///     lr: Learning rate, >= 0. Default 1e-3.
            ///     momentum: Momentum factor, >= 0. Default 0.
            ///     dampening: Dampening of the momentum, >= 0. Default 0.
            ///     weight_decay: L2 penalty, >= 0. Default 0.
            ///     nesterov: Nesterov momentum (needs momentum > 0 and dampening 0). Default False.
        }
        reset forgets "the momentum buffer and its dtype",
        step refuses "its dtype",
        stub [
            ("__new__", "(lr: float, momentum: float, dampening: float, weight_decay: float, nesterov: bool) -> Sgd"),
        ]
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
            Ok(Self { inner: Lazy::new(config)? })
        }
        fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
            crate::errors::map_ref(slf, |this| -> String {
                let c = &this.inner.config;
                format!("Sgd(lr={}, momentum={}, nesterov={})", c.lr, c.momentum, c.nesterov)
            })
        }
    }
}
