//! `Mlp`, its `Activation` and `FitReport`.

use metampc::nn::{self as nn, Activation, Architecture, FineTuner, Mlp, Samples};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::loss::loss_arg;
use super::network::PyMlp;
use super::optim::with_optimizer;
use crate::convert::{matrix, to_matrix, to_vector, vector};
use crate::errors::{config_error, nn_error};
use crate::errors::{detach, detach_interruptible};

/// `Mlp.fit`s below this many parameter-sample-steps (about a millisecond) run on the calling
/// thread: the worker thread that makes a longer fit stop on Ctrl-C would cost more than them,
/// and users call such fits once per control step.
const SHORT_FIT: usize = 1 << 20;

mirror_enum! {
    /// Hidden-layer activation of an `Mlp`. Where an activation is expected, its lower-case name
    /// (`"relu"`, `"tanh"`, `"silu"`, `"softplus"`) is accepted too.
    ///
    /// Members:
    ///     RELU: `max(z, 0)`, the default.
    ///     TANH: `tanh(z)`.
    ///     SILU: `z * sigmoid(z)`.
    ///     SOFTPLUS: `ln(1 + e^z)`.
    "Activation": PyActivation <=> Activation {
        /// max(z, 0).
        RELU = Relu,
        /// tanh(z).
        TANH = Tanh,
        /// z * sigmoid(z).
        SILU = Silu,
        /// ln(1 + e^z).
        SOFTPLUS = Softplus,
    }
}

/// An `Activation` or its name.
pub(crate) fn activation_arg(obj: &Bound<'_, PyAny>) -> PyResult<Activation> {
    if let Ok(a) = obj.extract::<PyActivation>() {
        return Ok(a.into());
    }
    let name: String = obj.extract().map_err(|_| config_error("activation: expected an Activation or a name"))?;
    Activation::from_name(&name)
        .ok_or_else(|| config_error(format!("activation: expected one of relu, tanh, silu, softplus; got {name:?}")))
}

#[pymethods]
impl PyMlp {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            ("__new__", "(layer_sizes: Sequence[int], activation: _ActivationLike | None, seed: int) -> Mlp"),
            (
                "from_params",
                "(layer_sizes: Sequence[int], params: _ArrayLike, activation: _ActivationLike | None) -> Mlp",
            ),
            ("layer_sizes", "list[int]"),
            ("activation", "Activation"),
            ("num_params", "int"),
            ("input_dim", "int"),
            ("output_dim", "int"),
            ("params", "_F64Array"),
            ("set_params", "(params: _ArrayLike) -> None"),
            ("state_dict", "() -> dict[str, _F64Array]"),
            ("forward", "(x: _ArrayLike) -> _F64Array"),
            ("__call__", "(x: _ArrayLike) -> _F64Array"),
            ("backward", "(grad_output: _ArrayLike) -> tuple[_F64Array, _F64Array]"),
            ("loss", "(x: _ArrayLike, y: _ArrayLike, loss: _LossLike | None) -> float"),
            ("loss_and_gradient", "(x: _ArrayLike, y: _ArrayLike, loss: _LossLike | None) -> tuple[float, _F64Array]"),
            (
                "hessian_vector_product",
                "(x: _ArrayLike, y: _ArrayLike, direction: _ArrayLike, loss: _LossLike | None) -> tuple[float, _F64Array]",
            ),
            ("input_jacobian", "(x: _ArrayLike) -> tuple[_F64Array, _F64Array]"),
            (
                "fit",
                "(optimizer: Adam | Sgd, x: _ArrayLike, y: _ArrayLike, steps: int, loss: _LossLike | None) -> FitReport",
            ),
            ("save", "(path: str | os.PathLike[str]) -> None"),
            ("load", "(path: str | os.PathLike[str]) -> Mlp"),
            ("load_weights", "(path: str | os.PathLike[str]) -> None"),
            ("copy", "() -> Mlp"),
            ("__copy__", "() -> Mlp"),
            ("__deepcopy__", "(_memo: Any) -> Mlp"),
        ]
    }
    #[new]
    #[pyo3(signature = (layer_sizes, activation = None, seed = 0))]
    fn new(
        #[pyo3(from_py_with = crate::convert::counts)] layer_sizes: Vec<usize>,
        activation: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::seed)] seed: u64,
    ) -> PyResult<Self> {
        let act = activation.map(activation_arg).transpose()?.unwrap_or_default();
        Ok(Self::wrap(Mlp::new(&layer_sizes, act, seed).map_err(nn_error)?))
    }

    /// An MLP with the given weights.
    ///
    /// Arguments:
    ///     layer_sizes: Widths, input first, as for the constructor.
    ///     params: Flat float64 parameters, shape `(num_params,)`, in torch's state_dict order.
    ///     activation: Hidden activation, an `Activation` or its name. Default `Activation.RELU`.
    ///
    /// Raises:
    ///     ConfigurationError: If the architecture is invalid.
    ///     BadInputError: If `params` has the wrong length or dtype or is not finite.
    #[staticmethod]
    #[pyo3(signature = (layer_sizes, params, activation = None))]
    fn from_params(
        #[pyo3(from_py_with = crate::convert::counts)] layer_sizes: Vec<usize>,
        params: &Bound<'_, PyAny>,
        activation: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let act = activation.map(activation_arg).transpose()?.unwrap_or_default();
        let arch = Architecture::new(&layer_sizes, act).map_err(nn_error)?;
        let p = vector(params, "params", Some(arch.num_params()))?;
        Ok(Self::wrap(Mlp::from_params(arch, p).map_err(nn_error)?))
    }

    /// Layer sizes, input first.
    #[getter]
    fn layer_sizes(slf: &Bound<'_, Self>) -> PyResult<Vec<usize>> {
        crate::errors::map_ref(slf, |this| -> Vec<usize> { this.inner.architecture().sizes().to_vec() })
    }
    /// Hidden activation.
    #[getter]
    fn activation(slf: &Bound<'_, Self>) -> PyResult<PyActivation> {
        crate::errors::with_ref(slf, |this| Ok(this.inner.architecture().activation().into()))
    }
    /// Length of the parameter vector.
    #[getter]
    fn num_params(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.inner.architecture().num_params() })
    }
    /// Input width.
    #[getter]
    fn input_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.inner.architecture().input_dim() })
    }
    /// Output width.
    #[getter]
    fn output_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.inner.architecture().output_dim() })
    }
    /// A copy of the flat parameter vector.
    #[getter]
    fn params<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::errors::map_ref(slf, |this| -> Bound<'py, PyArray1<f64>> { to_vector(py, this.inner.params().to_vec()) })
    }
    /// Copies new weights in place; on error the weights stay as they were.
    ///
    /// Arguments:
    ///     params: Flat float64 parameters, shape `(num_params,)`.
    ///
    /// Raises:
    ///     BadInputError: If `params` has the wrong length or dtype or is not finite.
    fn set_params(slf: &Bound<'_, Self>, params: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let p = vector(params, "params", Some(this.inner.architecture().num_params()))?;
            this.inner.set_params(&p).map_err(nn_error)
        })
    }

    /// The parameters under torch's names, for `torch.nn.Sequential.load_state_dict` (after
    /// `torch.from_numpy`).
    ///
    /// Returns:
    ///     `{"0.weight": (out, in), "0.bias": (out,), "2.weight": ..., ...}`, copies of the weights.
    fn state_dict<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::errors::with_ref(slf, |this| -> PyResult<Bound<'py, PyDict>> {
            let arch = this.inner.architecture();
            let dict = PyDict::new(py);
            for l in 0..arch.num_layers() {
                let (fan_in, fan_out) = (arch.sizes()[l], arch.sizes()[l + 1]);
                let w = this.inner.params()[arch.weight_range(l)].to_vec();
                dict.set_item(format!("{}.weight", 2 * l), to_matrix(py, w, fan_out, fan_in)?)?;
                dict.set_item(
                    format!("{}.bias", 2 * l),
                    to_vector(py, this.inner.params()[arch.bias_range(l)].to_vec()),
                )?;
            }
            Ok(dict)
        })
    }

    /// The network's outputs for a batch; also what calling the MLP does. Keeps what `backward`
    /// needs.
    ///
    /// Arguments:
    ///     x: Inputs, float64 of shape `(batch, input_dim)`.
    ///
    /// Returns:
    ///     The outputs, shape `(batch, output_dim)`.
    ///
    /// Raises:
    ///     BadInputError: If `x` is not a 2-D float64 array with `input_dim` columns, or is not
    ///         finite.
    fn forward<'py>(slf: &Bound<'_, Self>, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyAny>> {
            let xm = this.inputs(x)?;
            this.ensure_capacity(xm.rows)?;
            let n_out = this.inner.architecture().output_dim();
            let mut out = vec![0.0; xm.rows * n_out];
            let Self { inner, ws } = this;
            detach(py, || inner.forward(ws, &xm.data, &mut out))?.map_err(nn_error)?;
            to_matrix(py, out, xm.rows, n_out)
        })
    }

    /// `__call__` is `forward`.
    fn __call__<'py>(slf: &Bound<'_, Self>, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        Self::forward(slf, py, x)
    }

    /// Back-propagates through the last `forward`.
    ///
    /// Arguments:
    ///     grad_output: `dL/dy`, shape `(batch, output_dim)` with the batch of the last `forward`.
    ///
    /// Returns:
    ///     `(dL/dparams (num_params,), dL/dx (batch, input_dim))`.
    ///
    /// Raises:
    ///     BadInputError: If the shape differs from the last forward's output, or no forward ran.
    fn backward<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        grad_output: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyTuple>> {
            let g = matrix(grad_output, "grad_output", Some(this.inner.architecture().output_dim()))?;
            let mut param_grad = vec![0.0; this.inner.architecture().num_params()];
            let mut input_grad = vec![0.0; g.rows * this.inner.architecture().input_dim()];
            let Self { inner, ws } = this;
            detach(py, || inner.backward(ws, &g.data, &mut param_grad, Some(&mut input_grad)))?.map_err(nn_error)?;
            let n_in = this.inner.architecture().input_dim();
            PyTuple::new(py, [to_vector(py, param_grad).into_any(), to_matrix(py, input_grad, g.rows, n_in)?])
        })
    }

    /// The loss of the network's predictions.
    ///
    /// Arguments:
    ///     x: Inputs, shape `(batch, input_dim)`.
    ///     y: Targets, shape `(batch, output_dim)`.
    ///     loss: A `Loss` or its name. Default MSE.
    ///
    /// Returns:
    ///     The mean loss over the batch and the outputs.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong, the batch is empty or a value is not finite.
    ///     ConfigurationError: If the loss is unknown.
    #[pyo3(signature = (x, y, loss = None))]
    fn loss(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        x: &Bound<'_, PyAny>,
        y: &Bound<'_, PyAny>,
        loss: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<f64> {
        crate::errors::with_mut(slf, |this| -> PyResult<f64> {
            let loss = loss.map(loss_arg).transpose()?.unwrap_or_default();
            let (xm, ym) = this.supervised(x, y)?;
            this.ensure_capacity(xm.rows)?;
            let Self { inner, ws } = this;
            detach(py, || inner.loss(ws, &xm.data, &ym.data, loss))?.map_err(nn_error)
        })
    }

    /// The loss and its gradient with respect to the parameters.
    ///
    /// Arguments:
    ///     x: Inputs, shape `(batch, input_dim)`.
    ///     y: Targets, shape `(batch, output_dim)`.
    ///     loss: A `Loss` or its name. Default MSE.
    ///
    /// Returns:
    ///     `(loss, gradient (num_params,))`.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong, the batch is empty or a value is not finite.
    ///     ConfigurationError: If the loss is unknown.
    #[pyo3(signature = (x, y, loss = None))]
    fn loss_and_gradient<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        y: &Bound<'py, PyAny>,
        loss: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
        crate::errors::with_mut(slf, |this| -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
            let loss = loss.map(loss_arg).transpose()?.unwrap_or_default();
            let (xm, ym) = this.supervised(x, y)?;
            this.ensure_capacity(xm.rows)?;
            let mut grad = vec![0.0; this.inner.architecture().num_params()];
            let Self { inner, ws } = this;
            let value =
                detach(py, || inner.loss_and_gradient(ws, &xm.data, &ym.data, loss, &mut grad))?.map_err(nn_error)?;
            Ok((value, to_vector(py, grad)))
        })
    }

    /// The exact Hessian-vector product of the loss with respect to the parameters (forward over
    /// reverse mode, no finite differences), what second-order MAML needs.
    ///
    /// Arguments:
    ///     x: Inputs, shape `(batch, input_dim)`.
    ///     y: Targets, shape `(batch, output_dim)`.
    ///     direction: The vector `v`, shape `(num_params,)`.
    ///     loss: A `Loss` or its name. Default MSE.
    ///
    /// Returns:
    ///     `(loss, H v (num_params,))`.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong, the batch is empty or a value is not finite.
    ///     ConfigurationError: If the loss is unknown.
    #[pyo3(signature = (x, y, direction, loss = None))]
    fn hessian_vector_product<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        y: &Bound<'py, PyAny>,
        direction: &Bound<'py, PyAny>,
        loss: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
        crate::errors::with_mut(slf, |this| -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
            let loss = loss.map(loss_arg).transpose()?.unwrap_or_default();
            let (xm, ym) = this.supervised(x, y)?;
            let v = vector(direction, "direction", Some(this.inner.architecture().num_params()))?;
            this.ensure_capacity(xm.rows)?;
            let mut out = vec![0.0; this.inner.architecture().num_params()];
            let Self { inner, ws } = this;
            let value = detach(py, || inner.hessian_vector_product(ws, &xm.data, &ym.data, loss, &v, &mut out))?
                .map_err(nn_error)?;
            Ok((value, to_vector(py, out)))
        })
    }

    /// The output and input Jacobian of one sample, what the MPC's linearization uses.
    ///
    /// Arguments:
    ///     x: One input, shape `(input_dim,)`.
    ///
    /// Returns:
    ///     `(y (output_dim,), dy/dx (output_dim, input_dim))`.
    ///
    /// Raises:
    ///     BadInputError: If `x` has the wrong length or dtype or is not finite.
    fn input_jacobian<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyTuple>> {
            let (n_in, n_out) = (this.inner.architecture().input_dim(), this.inner.architecture().output_dim());
            let xv = vector(x, "x", Some(n_in))?;
            let mut y = vec![0.0; n_out];
            let mut jac = vec![0.0; n_out * n_in];
            let Self { inner, ws } = this;
            detach(py, || inner.input_jacobian(ws, &xv, Some(&mut y), &mut jac))?.map_err(nn_error)?;
            PyTuple::new(py, [to_vector(py, y).into_any(), to_matrix(py, jac, n_out, n_in)?])
        })
    }

    /// Fine-tunes in place: `steps` full-batch steps of `optimizer` on `(x, y)`. The optimizer
    /// keeps its state (moments, step count) across calls.
    ///
    /// Arguments:
    ///     optimizer: An `Adam` or an `Sgd`.
    ///     x: Inputs, shape `(batch, input_dim)`.
    ///     y: Targets, shape `(batch, output_dim)`.
    ///     steps: Optimizer steps to take.
    ///     loss: A `Loss` or its name. Default MSE.
    ///
    /// Returns:
    ///     A `FitReport` with the loss before the first and after the last step.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong, a value is not finite, a gradient turns
    ///         non-finite (the weights are then those before that step) or `optimizer` is neither.
    ///     ConfigurationError: If the loss is unknown.
    #[pyo3(signature = (optimizer, x, y, steps, loss = None))]
    fn fit(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        optimizer: &Bound<'_, PyAny>,
        x: &Bound<'_, PyAny>,
        y: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = crate::convert::count)] steps: usize,
        loss: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<FitReport> {
        crate::errors::with_mut(slf, |this| -> PyResult<FitReport> {
            let loss = loss.map(loss_arg).transpose()?.unwrap_or_default();
            let (xm, ym) = this.supervised(x, y)?;
            this.inner.architecture().check_batch(xm.rows).map_err(nn_error)?;
            let mut tuner = FineTuner::new(this.inner.architecture(), xm.rows, loss);
            let work = steps.saturating_mul(xm.rows).saturating_mul(this.inner.architecture().num_params());
            let inner = &mut this.inner;
            let report = with_optimizer(optimizer, |opt| {
                let samples = Samples::new(&xm.data, &ym.data);
                if work < SHORT_FIT {
                    detach(py, || tuner.fit(inner, opt, samples, steps))?.map_err(nn_error)
                } else {
                    detach_interruptible(py, |stop| tuner.fit_interruptible(inner, opt, samples, steps, stop))?
                        .map_err(nn_error)
                }
            })?;
            Ok(report.into())
        })
    }

    /// Saves the weights as a safetensors file: torch's state_dict names, the architecture in the
    /// metadata (`safetensors.torch.load_file` reads it).
    ///
    /// Arguments:
    ///     path: The file to write.
    ///
    /// Raises:
    ///     MetampcIOError: If the file cannot be written.
    fn save(slf: &Bound<'_, Self>, path: std::path::PathBuf) -> PyResult<()> {
        crate::errors::with_ref(slf, |this| -> PyResult<()> { nn::io::save(&this.inner, path).map_err(nn_error) })
    }

    /// Loads an MLP saved by `save`, architecture and weights.
    ///
    /// Arguments:
    ///     path: A safetensors file written by `save`.
    ///
    /// Raises:
    ///     MetampcIOError: If the file cannot be read.
    ///     WeightsFileError: If it is not a metampc weights file, is corrupted or holds non-finite
    ///         weights.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        Ok(Self::wrap(nn::io::load(path).map_err(nn_error)?))
    }

    /// Loads the weights of a file written by `save` into this MLP; on error the weights stay.
    ///
    /// Arguments:
    ///     path: A safetensors file written by `save`.
    ///
    /// Raises:
    ///     MetampcIOError: If the file cannot be read.
    ///     WeightsFileError: If the file's architecture differs from this MLP's, or it is corrupted
    ///         or holds non-finite weights.
    fn load_weights(slf: &Bound<'_, Self>, path: std::path::PathBuf) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            nn::io::load_into(&mut this.inner, path).map_err(nn_error)
        })
    }

    /// An independent copy.
    fn copy(slf: &Bound<'_, Self>) -> PyResult<Self> {
        crate::errors::map_ref(slf, |this| -> Self { Self::wrap(this.inner.clone()) })
    }

    fn __copy__(slf: &Bound<'_, Self>) -> PyResult<Self> {
        crate::errors::with_ref(slf, |this| Ok(Self::wrap(this.inner.clone())))
    }

    fn __deepcopy__(slf: &Bound<'_, Self>, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        crate::errors::with_ref(slf, |this| Ok(Self::wrap(this.inner.clone())))
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::errors::map_ref(slf, |this| -> String {
            format!(
                "Mlp({:?}, activation='{}')",
                this.inner.architecture().sizes(),
                this.inner.architecture().activation()
            )
        })
    }
}

py_report! {
    /// What `Mlp.fit` did.
    "FitReport": FitReport from nn::FitReport {
        /// Loss before the first step.
        loss_before: f64,
        /// Loss after the last step.
        loss_after: f64,
        /// Steps taken.
        steps: usize,
    }
    repr(s) format!("FitReport(loss_before={:.6e}, loss_after={:.6e}, steps={})", s.loss_before, s.loss_after, s.steps);
}
