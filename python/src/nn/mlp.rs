//! `Mlp`, its `Activation` and `FitReport`.

use metampc::nn::{self as nn, Activation, Architecture, Dtype, FineTuner, Loss, Mlp, Samples, Workspace};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::dtype::{NetReal, PyDtype, dispatch, dtype_arg, with_dtype};
use super::loss::loss_arg;
use super::network::{PyMlp, Typed};
use super::optim::with_optimizer;
use crate::convert::{matrix_of, to_matrix, to_vector, vector_of};
use crate::errors::{bad_input, config_error, nn_error};
use crate::errors::{detach, detach_interruptible};

/// `Mlp.fit`s below this many parameter-sample-steps (about 5 ms in float64, half that in
/// float32; Ctrl-C is answered when they return, well within the 0.5 s promised) run on the
/// calling thread: the worker thread that makes a longer fit stop on Ctrl-C costs more than
/// such a fit on a busy machine (waking the waiting thread takes the scheduler's latency), and
/// users call them once per control step. At 2^20 the paper's update (20 Adam steps on 20
/// samples, 9 091 weights: 3.6e6) went to the worker, whose wake-up made its median 1.7 ms
/// against 0.85 ms on the calling thread, on the shared 2-core machine under load.
const SHORT_FIT: usize = 1 << 24;

mirror_enum! {
    /// Hidden-layer activation of an `Mlp`. Where an activation is expected, its lower-case name
    /// (`"relu"`, `"tanh"`, `"silu"`, `"softplus"`) is accepted too.
    "Activation": PyActivation <=> Activation {
        /// `max(z, 0)`, the default.
        RELU = Relu,
        /// `tanh(z)`.
        TANH = Tanh,
        /// `z * sigmoid(z)`.
        SILU = Silu,
        /// `ln(1 + e^z)`.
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

/// The bodies of `Mlp`'s methods, one generic function per method for both dtypes.
impl<T: NetReal> Typed<T> {
    fn params<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        to_vector(py, self.mlp.params().to_vec()).into_any()
    }

    fn set_params(&mut self, params: &Bound<'_, PyAny>) -> PyResult<()> {
        let p = vector_of::<T>(params, "params", Some(self.mlp.architecture().num_params()))?;
        self.mlp.set_params(&p).map_err(nn_error)
    }

    fn state_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let arch = self.mlp.architecture();
        let params = self.mlp.params();
        let dict = PyDict::new(py);
        for l in 0..arch.num_layers() {
            let (fan_in, fan_out) = (arch.sizes()[l], arch.sizes()[l + 1]);
            dict.set_item(
                format!("{}.weight", 2 * l),
                to_matrix(py, params[arch.weight_range(l)].to_vec(), fan_out, fan_in)?,
            )?;
            dict.set_item(format!("{}.bias", 2 * l), to_vector(py, params[arch.bias_range(l)].to_vec()))?;
        }
        Ok(dict)
    }

    fn forward<'py>(&mut self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let xm = self.inputs(x)?;
        self.ensure_capacity(xm.rows)?;
        let n_out = self.mlp.architecture().output_dim();
        let mut out = vec![T::ZERO; xm.rows * n_out];
        let Self { mlp, ws } = self;
        detach(py, || mlp.forward(ws, &xm.data, &mut out))?.map_err(nn_error)?;
        to_matrix(py, out, xm.rows, n_out)
    }

    fn backward<'py>(&mut self, py: Python<'py>, grad_output: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyTuple>> {
        let (n_in, n_out, n_params) = dims(self.mlp.architecture());
        let g = matrix_of::<T>(grad_output, "grad_output", Some(n_out))?;
        let mut param_grad = vec![T::ZERO; n_params];
        let mut input_grad = vec![T::ZERO; g.rows * n_in];
        let Self { mlp, ws } = self;
        detach(py, || mlp.backward(ws, &g.data, &mut param_grad, Some(&mut input_grad)))?.map_err(nn_error)?;
        PyTuple::new(py, [to_vector(py, param_grad).into_any(), to_matrix(py, input_grad, g.rows, n_in)?])
    }

    fn loss(&mut self, py: Python<'_>, x: &Bound<'_, PyAny>, y: &Bound<'_, PyAny>, loss: Loss) -> PyResult<f64> {
        let (xm, ym) = self.supervised(x, y)?;
        self.ensure_capacity(xm.rows)?;
        let Self { mlp, ws } = self;
        Ok(detach(py, || mlp.loss(ws, &xm.data, &ym.data, loss))?.map_err(nn_error)?.to_f64())
    }

    /// The loss and a vector of the parameters' length that `pass` computes with it on `(x, y)`.
    fn loss_and_vector<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        y: &Bound<'py, PyAny>,
        pass: impl Send + FnOnce(&Mlp<T>, &mut Workspace<T>, &[T], &[T], &mut [T]) -> nn::Result<T>,
    ) -> PyResult<(f64, Bound<'py, PyAny>)> {
        let (xm, ym) = self.supervised(x, y)?;
        self.ensure_capacity(xm.rows)?;
        let mut out = vec![T::ZERO; self.mlp.architecture().num_params()];
        let Self { mlp, ws } = self;
        let value = detach(py, || pass(mlp, ws, &xm.data, &ym.data, &mut out))?.map_err(nn_error)?;
        Ok((value.to_f64(), to_vector(py, out).into_any()))
    }

    fn loss_and_gradient<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        y: &Bound<'py, PyAny>,
        loss: Loss,
    ) -> PyResult<(f64, Bound<'py, PyAny>)> {
        self.loss_and_vector(py, x, y, |mlp, ws, x, y, grad| mlp.loss_and_gradient(ws, x, y, loss, grad))
    }

    fn hessian_vector_product<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        y: &Bound<'py, PyAny>,
        direction: &Bound<'py, PyAny>,
        loss: Loss,
    ) -> PyResult<(f64, Bound<'py, PyAny>)> {
        let v = vector_of::<T>(direction, "direction", Some(self.mlp.architecture().num_params()))?;
        self.loss_and_vector(py, x, y, |mlp, ws, x, y, out| mlp.hessian_vector_product(ws, x, y, loss, &v, out))
    }

    fn input_jacobian<'py>(&mut self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyTuple>> {
        let (n_in, n_out, _) = dims(self.mlp.architecture());
        let xv = vector_of::<T>(x, "x", Some(n_in))?;
        let mut y = vec![T::ZERO; n_out];
        let mut jac = vec![T::ZERO; n_out * n_in];
        let Self { mlp, ws } = self;
        detach(py, || mlp.input_jacobian(ws, &xv, Some(&mut y), &mut jac))?.map_err(nn_error)?;
        PyTuple::new(py, [to_vector(py, y).into_any(), to_matrix(py, jac, n_out, n_in)?])
    }

    fn fit(
        &mut self,
        py: Python<'_>,
        optimizer: &Bound<'_, PyAny>,
        x: &Bound<'_, PyAny>,
        y: &Bound<'_, PyAny>,
        steps: usize,
        loss: Loss,
    ) -> PyResult<FitReport> {
        let (xm, ym) = self.supervised(x, y)?;
        let arch = self.mlp.architecture();
        arch.check_batch(xm.rows).map_err(nn_error)?;
        let mut tuner = FineTuner::<T>::new(arch, xm.rows, loss);
        let work = steps.saturating_mul(xm.rows).saturating_mul(arch.num_params());
        let mlp = &mut self.mlp;
        let report = with_optimizer::<T, _>(optimizer, |opt| {
            let samples = Samples::new(&xm.data, &ym.data);
            if work < SHORT_FIT {
                detach(py, || tuner.fit(mlp, opt, samples, steps))?.map_err(nn_error)
            } else {
                detach_interruptible(py, |stop| tuner.fit_interruptible(mlp, opt, samples, steps, stop))?
                    .map_err(nn_error)
            }
        })?;
        Ok(report.into())
    }

    /// A copy in `U`: exact from float32 to float64, rounded to nearest the other way.
    fn astype<U: NetReal>(&self) -> PyResult<PyMlp> {
        let params: Vec<U> = self.mlp.params().iter().map(|&v| U::from_f64(v.to_f64())).collect();
        if let Some(i) = params.iter().position(|v| !v.is_finite()) {
            return Err(bad_input(format!(
                "astype: weight {i} ({}) is beyond {}'s range",
                self.mlp.params()[i],
                U::DTYPE
            )));
        }
        Ok(PyMlp::wrap(Mlp::<U>::from_params(self.mlp.architecture().clone(), params).map_err(nn_error)?))
    }
}

/// `(input_dim, output_dim, num_params)`.
fn dims(arch: &Architecture) -> (usize, usize, usize) {
    (arch.input_dim(), arch.output_dim(), arch.num_params())
}

#[pymethods]
impl PyMlp {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            (
                "__new__",
                "(layer_sizes: Sequence[int], activation: _ActivationLike | None, seed: int, dtype: _DtypeLike | None) -> Mlp",
            ),
            (
                "from_params",
                "(layer_sizes: Sequence[int], params: _ArrayLike, activation: _ActivationLike | None, dtype: _DtypeLike | None) -> Mlp",
            ),
            ("layer_sizes", "list[int]"),
            ("activation", "Activation"),
            ("dtype", "Dtype"),
            ("num_params", "int"),
            ("input_dim", "int"),
            ("output_dim", "int"),
            ("params", "_FloatArray"),
            ("set_params", "(params: _ArrayLike) -> None"),
            ("state_dict", "() -> dict[str, _FloatArray]"),
            ("forward", "(x: _ArrayLike) -> _FloatArray"),
            ("__call__", "(x: _ArrayLike) -> _FloatArray"),
            ("backward", "(grad_output: _ArrayLike) -> tuple[_FloatArray, _FloatArray]"),
            ("loss", "(x: _ArrayLike, y: _ArrayLike, loss: _LossLike | None) -> float"),
            (
                "loss_and_gradient",
                "(x: _ArrayLike, y: _ArrayLike, loss: _LossLike | None) -> tuple[float, _FloatArray]",
            ),
            (
                "hessian_vector_product",
                "(x: _ArrayLike, y: _ArrayLike, direction: _ArrayLike, loss: _LossLike | None) -> tuple[float, _FloatArray]",
            ),
            ("input_jacobian", "(x: _ArrayLike) -> tuple[_FloatArray, _FloatArray]"),
            (
                "fit",
                "(optimizer: Adam | Sgd, x: _ArrayLike, y: _ArrayLike, steps: int, loss: _LossLike | None) -> FitReport",
            ),
            ("astype", "(dtype: _DtypeLike) -> Mlp"),
            ("save", "(path: str | os.PathLike[str]) -> None"),
            ("load", "(path: str | os.PathLike[str], dtype: _DtypeLike | None) -> Mlp"),
            ("load_weights", "(path: str | os.PathLike[str]) -> None"),
            ("copy", "() -> Mlp"),
            ("__copy__", "() -> Mlp"),
            ("__deepcopy__", "(_memo: Any) -> Mlp"),
        ]
    }
    #[new]
    #[pyo3(signature = (layer_sizes, activation = None, seed = 0, dtype = None))]
    fn new(
        #[pyo3(from_py_with = crate::convert::counts)] layer_sizes: Vec<usize>,
        activation: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::seed)] seed: u64,
        dtype: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let act = activation.map(activation_arg).transpose()?.unwrap_or_default();
        with_dtype!(dtype_arg(dtype)?, T => Ok(Self::wrap(Mlp::<T>::new(&layer_sizes, act, seed).map_err(nn_error)?)))
    }

    /// An MLP with the given weights.
    ///
    /// Arguments:
    ///     layer_sizes: Widths, input first, as for the constructor.
    ///     params: Flat parameters of `dtype`, shape `(num_params,)`, in torch's state_dict order.
    ///     activation: Hidden activation, an `Activation` or its name. Default `Activation.RELU`.
    ///     dtype: The network's `Dtype` or its name, also that of `params`. Default float64.
    ///
    /// Raises:
    ///     ConfigurationError: If the architecture is invalid, or the dtype unknown.
    ///     BadInputError: If `params` has the wrong length or dtype or is not finite.
    #[staticmethod]
    #[pyo3(signature = (layer_sizes, params, activation = None, dtype = None))]
    fn from_params(
        #[pyo3(from_py_with = crate::convert::counts)] layer_sizes: Vec<usize>,
        params: &Bound<'_, PyAny>,
        activation: Option<&Bound<'_, PyAny>>,
        dtype: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let act = activation.map(activation_arg).transpose()?.unwrap_or_default();
        let arch = Architecture::new(&layer_sizes, act).map_err(nn_error)?;
        with_dtype!(dtype_arg(dtype)?, T => {
            let p = vector_of::<T>(params, "params", Some(arch.num_params()))?;
            Ok(Self::wrap(Mlp::from_params(arch, p).map_err(nn_error)?))
        })
    }

    /// Layer sizes, input first.
    #[getter]
    fn layer_sizes(slf: &Bound<'_, Self>) -> PyResult<Vec<usize>> {
        crate::errors::map_ref(slf, |this| -> Vec<usize> { this.architecture().sizes().to_vec() })
    }
    /// Hidden activation.
    #[getter]
    fn activation(slf: &Bound<'_, Self>) -> PyResult<PyActivation> {
        crate::errors::map_ref(slf, |this| -> PyActivation { this.architecture().activation().into() })
    }
    /// The float type of the weights, the arrays taken and the arrays returned.
    #[getter]
    fn dtype(slf: &Bound<'_, Self>) -> PyResult<PyDtype> {
        crate::errors::map_ref(slf, |this| -> PyDtype { this.net.dtype().into() })
    }
    /// Length of the parameter vector.
    #[getter]
    fn num_params(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.architecture().num_params() })
    }
    /// Input width.
    #[getter]
    fn input_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.architecture().input_dim() })
    }
    /// Output width.
    #[getter]
    fn output_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_ref(slf, |this| -> usize { this.architecture().output_dim() })
    }
    /// A copy of the flat parameter vector, in the network's dtype.
    #[getter]
    fn params<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::errors::map_ref(slf, |this| -> Bound<'py, PyAny> { dispatch!(&this.net, t => t.params(py)) })
    }
    /// Copies new weights in place; on error the weights stay as they were.
    ///
    /// Arguments:
    ///     params: Flat parameters in the network's dtype, shape `(num_params,)`.
    ///
    /// Raises:
    ///     BadInputError: If `params` has the wrong length or dtype or is not finite.
    fn set_params(slf: &Bound<'_, Self>, params: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> { dispatch!(&mut this.net, t => t.set_params(params)) })
    }

    /// The parameters under torch's names, for `torch.nn.Sequential.load_state_dict` (after
    /// `torch.from_numpy`).
    ///
    /// Returns:
    ///     `{"0.weight": (out, in), "0.bias": (out,), "2.weight": ..., ...}`, copies of the weights
    ///     in the network's dtype.
    fn state_dict<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::errors::with_ref(slf, |this| -> PyResult<Bound<'py, PyDict>> {
            dispatch!(&this.net, t => t.state_dict(py))
        })
    }

    /// The network's outputs for a batch; also what calling the MLP does. Keeps what `backward`
    /// needs.
    ///
    /// Arguments:
    ///     x: Inputs of shape `(batch, input_dim)`, in the network's dtype.
    ///
    /// Returns:
    ///     The outputs, shape `(batch, output_dim)`, in the network's dtype.
    ///
    /// Raises:
    ///     BadInputError: If `x` is not a 2-D array of the network's dtype with `input_dim`
    ///         columns, or is not finite.
    fn forward<'py>(slf: &Bound<'_, Self>, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyAny>> {
            dispatch!(&mut this.net, t => t.forward(py, x))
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
            dispatch!(&mut this.net, t => t.backward(py, grad_output))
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
    ///     The mean loss over the batch, as a Python float.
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
            dispatch!(&mut this.net, t => t.loss(py, x, y, loss))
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
    ) -> PyResult<(f64, Bound<'py, PyAny>)> {
        crate::errors::with_mut(slf, |this| -> PyResult<(f64, Bound<'py, PyAny>)> {
            let loss = loss.map(loss_arg).transpose()?.unwrap_or_default();
            dispatch!(&mut this.net, t => t.loss_and_gradient(py, x, y, loss))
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
    ) -> PyResult<(f64, Bound<'py, PyAny>)> {
        crate::errors::with_mut(slf, |this| -> PyResult<(f64, Bound<'py, PyAny>)> {
            let loss = loss.map(loss_arg).transpose()?.unwrap_or_default();
            dispatch!(&mut this.net, t => t.hessian_vector_product(py, x, y, direction, loss))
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
            dispatch!(&mut this.net, t => t.input_jacobian(py, x))
        })
    }

    /// Fine-tunes in place: `steps` full-batch steps of `optimizer` on `(x, y)`. The optimizer
    /// keeps its state (moments, step count) across calls.
    ///
    /// Arguments:
    ///     optimizer: An `Adam` or an `Sgd`, whose state is in this network's dtype or not yet
    ///         made.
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
    ///         non-finite (the weights are then those before that step), `optimizer` is neither
    ///         or its state is of the other dtype.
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
            dispatch!(&mut this.net, t => t.fit(py, optimizer, x, y, steps, loss))
        })
    }

    /// A copy in another dtype: exact from float32 to float64, each weight rounded to the
    /// nearest float32 the other way.
    ///
    /// Arguments:
    ///     dtype: `Dtype.FLOAT32` or `Dtype.FLOAT64`, or its name.
    ///
    /// Returns:
    ///     The converted copy (a copy even when the dtype is this network's).
    ///
    /// Raises:
    ///     ConfigurationError: If the dtype is unknown.
    ///     BadInputError: If a float64 weight is beyond float32's range.
    fn astype(slf: &Bound<'_, Self>, dtype: &Bound<'_, PyAny>) -> PyResult<Self> {
        let dtype = dtype_arg(Some(dtype))?;
        crate::errors::with_ref(slf, |this| -> PyResult<Self> {
            dispatch!(&this.net, t => with_dtype!(dtype, U => t.astype::<U>()))
        })
    }

    /// Saves the weights as a safetensors file: torch's state_dict names, the architecture in the
    /// metadata (`safetensors.torch.load_file` reads it), tensors in the network's dtype.
    ///
    /// Arguments:
    ///     path: The file to write.
    ///
    /// Raises:
    ///     MetampcIOError: If the file cannot be written.
    fn save(slf: &Bound<'_, Self>, path: std::path::PathBuf) -> PyResult<()> {
        crate::errors::with_ref(slf, |this| -> PyResult<()> {
            dispatch!(&this.net, t => nn::io::save(&t.mlp, &path).map_err(nn_error))
        })
    }

    /// Loads an MLP saved by `save`, architecture and weights.
    ///
    /// Arguments:
    ///     path: A safetensors file written by `save`.
    ///     dtype: The loaded network's `Dtype` or its name, whatever the file's: float32 weights
    ///         load exactly into float64, float64 ones round to nearest into float32. Default
    ///         float64.
    ///
    /// Raises:
    ///     MetampcIOError: If the file cannot be read.
    ///     WeightsFileError: If it is not a metampc weights file, is corrupted or holds non-finite
    ///         weights.
    ///     ConfigurationError: If the dtype is unknown.
    #[staticmethod]
    #[pyo3(signature = (path, dtype = None))]
    fn load(path: std::path::PathBuf, dtype: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        with_dtype!(dtype_arg(dtype)?, T => Ok(Self::wrap(nn::io::load_as::<T>(&path).map_err(nn_error)?)))
    }

    /// Loads the weights of a file written by `save` into this MLP, converted to its dtype; on
    /// error the weights stay.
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
            dispatch!(&mut this.net, t => nn::io::load_into(&mut t.mlp, &path).map_err(nn_error))
        })
    }

    /// An independent copy, of the same dtype.
    fn copy(slf: &Bound<'_, Self>) -> PyResult<Self> {
        crate::errors::map_ref(slf, |this| -> Self { Self { net: this.net.clone() } })
    }

    fn __copy__(slf: &Bound<'_, Self>) -> PyResult<Self> {
        Self::copy(slf)
    }

    fn __deepcopy__(slf: &Bound<'_, Self>, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        Self::copy(slf)
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::errors::map_ref(slf, |this| -> String {
            let arch = this.architecture();
            let dtype = match this.net.dtype() {
                Dtype::Float64 => String::new(),
                other => format!(", dtype='{other}'"),
            };
            format!("Mlp({:?}, activation='{}'{dtype})", arch.sizes(), arch.activation())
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
