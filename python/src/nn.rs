//! Bindings of the neural core: `Mlp`, `Loss`, `Adam`, `Sgd`, `Maml` and their reports.

use metampc::nn::{
    self as nn, Activation, Adam, AdamConfig, Architecture, FineTuner, Loss, Maml, MamlConfig, MamlOrder, Mlp,
    Optimizer, Samples, Sgd, SgdConfig, SupportQuery, TaskSplit, Workspace,
};
use numpy::{PyArray1, PyArrayMethods, PyReadwriteArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::convert::{Matrix, expect_rows, matrix, to_matrix, to_vector, vector};
use crate::errors::{bad_input, config_error, nn_error};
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

mirror_enum! {
    /// Order of the MAML meta-gradient. Where an order is expected, `"second"` or `"first"` is
    /// accepted too.
    ///
    /// Members:
    ///     SECOND: Exact: differentiates through the inner gradient steps (Hessian-vector
    ///         products). The default.
    ///     FIRST: First-order MAML: the query gradient at the adapted weights, about half the cost.
    "MamlOrder": PyMamlOrder <=> MamlOrder {
        /// Exact: differentiates through the inner gradient (Hessian-vector products).
        SECOND = Second,
        /// First-order approximation.
        FIRST = First,
    }
}

fn order_arg(obj: &Bound<'_, PyAny>) -> PyResult<MamlOrder> {
    if let Ok(o) = obj.extract::<PyMamlOrder>() {
        return Ok(o.into());
    }
    match obj.extract::<String>().ok().as_deref() {
        Some("second") => Ok(MamlOrder::Second),
        Some("first") => Ok(MamlOrder::First),
        _ => Err(config_error("order: expected MamlOrder.SECOND/FIRST or 'second'/'first'")),
    }
}

/// A mean-reduced regression loss: `Loss.mse()`, `Loss.l1()` or `Loss.huber(delta)`. Where a
/// loss is expected, the names `"mse"`, `"l1"` (or `"mae"`) and `"huber"` (delta 1) are accepted
/// too. Calling it, `loss(predictions, targets)`, returns the mean over every element of the two
/// arrays of one shape `(batch, outputs)`.
#[pyclass(module = "metampc._metampc", name = "Loss", frozen, from_py_object)]
#[derive(Clone, Copy)]
pub struct PyLoss {
    pub(crate) inner: Loss,
}

impl From<Loss> for PyLoss {
    fn from(inner: Loss) -> Self {
        Self { inner }
    }
}

impl From<PyLoss> for Loss {
    fn from(value: PyLoss) -> Self {
        value.inner
    }
}

impl crate::convert::FromPy for PyLoss {
    fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        loss_arg(obj).map(Self::from)
    }
}

#[pymethods]
impl PyLoss {
    /// Mean squared error.
    #[staticmethod]
    fn mse() -> Self {
        Self { inner: Loss::Mse }
    }
    /// Mean absolute error.
    #[staticmethod]
    fn l1() -> Self {
        Self { inner: Loss::L1 }
    }
    /// Huber loss: quadratic below `delta`, linear above it (torch's `HuberLoss`).
    ///
    /// Arguments:
    ///     delta: The threshold, > 0. Default 1.0.
    ///
    /// Raises:
    ///     ConfigurationError: If `delta` is not positive and finite.
    #[staticmethod]
    #[pyo3(signature = (delta = 1.0))]
    fn huber(#[pyo3(from_py_with = crate::convert::real)] delta: f64) -> PyResult<Self> {
        let inner = Loss::Huber { delta };
        inner.validate().map_err(nn_error)?;
        Ok(Self { inner })
    }
    /// The loss's name.
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    /// Pickling and copying: the constructor and its arguments.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let (py, class) = (slf.py(), slf.get_type());
        Ok(match slf.get().inner {
            Loss::Huber { delta } => (class.getattr("huber")?, PyTuple::new(py, [delta])?),
            Loss::Mse => (class.getattr("mse")?, PyTuple::empty(py)),
            Loss::L1 => (class.getattr("l1")?, PyTuple::empty(py)),
        })
    }
    /// Mean loss of `predictions` against `targets` (arrays of one shape).
    fn __call__(&self, predictions: &Bound<'_, PyAny>, targets: &Bound<'_, PyAny>) -> PyResult<f64> {
        let p = matrix(predictions, "predictions", None)?;
        let t = matrix(targets, "targets", Some(p.cols))?;
        expect_rows(&t, "targets", p.rows)?;
        self.inner.value(&p.data, &t.data).map_err(nn_error)
    }
    fn __repr__(&self) -> String {
        match self.inner {
            Loss::Huber { delta } => format!("Loss.huber({delta})"),
            other => format!("Loss.{}()", other.name()),
        }
    }
}

/// A `Loss` or one of the names `"mse"`, `"l1"` (or `"mae"`), `"huber"`.
pub(crate) fn loss_arg(obj: &Bound<'_, PyAny>) -> PyResult<Loss> {
    if let Ok(l) = obj.extract::<PyLoss>() {
        return Ok(l.inner);
    }
    match obj.extract::<String>().ok().as_deref() {
        Some("mse") => Ok(Loss::Mse),
        Some("l1") | Some("mae") => Ok(Loss::L1),
        Some("huber") => Ok(Loss::Huber { delta: 1.0 }),
        _ => Err(config_error("loss: expected a Loss or one of 'mse', 'l1', 'huber'")),
    }
}

/// A multilayer perceptron `Linear, act, ..., Linear` whose parameters are one flat float64
/// vector in the layout of torch's `nn.Sequential` state_dict (per layer the weight `(out, in)`
/// row-major, then the bias), initialized like torch's `nn.Linear` (uniform in
/// `+-1/sqrt(fan_in)`) from `seed`.
///
/// Threads: one Mlp serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Mlp, or put a lock around a shared one.
///
/// Arguments:
///     layer_sizes: Widths, input first: `[8, 64, 64, 64, 3]` is three hidden layers of 64.
///         At least two entries, none zero.
///     activation: Hidden activation, an `Activation` or its name. Default `Activation.RELU`.
///     seed: Seed of the initialization; equal seeds give equal weights on any machine.
///         Default 0.
///
/// Raises:
///     ConfigurationError: If `layer_sizes` has fewer than two entries or a zero, or the
///         activation is unknown.
#[pyclass(module = "metampc._metampc", name = "Mlp")]
pub struct PyMlp {
    pub(crate) inner: Mlp,
    ws: Workspace,
}

impl PyMlp {
    pub(crate) fn wrap(inner: Mlp) -> Self {
        let ws = inner.workspace(1);
        Self { inner, ws }
    }

    fn ensure_capacity(&mut self, batch: usize) -> PyResult<()> {
        if self.ws.capacity() < batch {
            self.inner.architecture().check_batch(batch).map_err(nn_error)?;
            self.ws = self.inner.workspace(batch);
        }
        Ok(())
    }

    fn inputs(&self, x: &Bound<'_, PyAny>) -> PyResult<Matrix> {
        matrix(x, "x", Some(self.inner.architecture().input_dim()))
    }

    fn supervised(&self, x: &Bound<'_, PyAny>, y: &Bound<'_, PyAny>) -> PyResult<(Matrix, Matrix)> {
        let xm = self.inputs(x)?;
        let ym = matrix(y, "y", Some(self.inner.architecture().output_dim()))?;
        expect_rows(&ym, "y", xm.rows)?;
        Ok((xm, ym))
    }
}

#[pymethods]
impl PyMlp {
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
    #[new]
    #[pyo3(signature = (lr = 1e-3, betas = (0.9, 0.999), eps = 1e-8, weight_decay = 0.0, decoupled_weight_decay = false))]
    fn new(
        #[pyo3(from_py_with = crate::convert::real)] lr: f64,
        #[pyo3(from_py_with = crate::convert::arg::<(f64, f64)>)] betas: (f64, f64),
        #[pyo3(from_py_with = crate::convert::real)] eps: f64,
        #[pyo3(from_py_with = crate::convert::real)] weight_decay: f64,
        decoupled_weight_decay: bool,
    ) -> PyResult<Self> {
        let config = AdamConfig::builder()
            .lr(lr)
            .betas(betas.0, betas.1)
            .eps(eps)
            .weight_decay(weight_decay)
            .decoupled_weight_decay(decoupled_weight_decay)
            .build()
            .map_err(nn_error)?;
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
    #[new]
    #[pyo3(signature = (lr = 1e-3, momentum = 0.0, dampening = 0.0, weight_decay = 0.0, nesterov = false))]
    fn new(
        #[pyo3(from_py_with = crate::convert::real)] lr: f64,
        #[pyo3(from_py_with = crate::convert::real)] momentum: f64,
        #[pyo3(from_py_with = crate::convert::real)] dampening: f64,
        #[pyo3(from_py_with = crate::convert::real)] weight_decay: f64,
        nesterov: bool,
    ) -> PyResult<Self> {
        let config = SgdConfig::builder()
            .lr(lr)
            .momentum(momentum)
            .dampening(dampening)
            .weight_decay(weight_decay)
            .nesterov(nesterov)
            .build()
            .map_err(nn_error)?;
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

py_report! {
    /// What one MAML meta-step did.
    "MetaStepReport": MetaStepReport from nn::MetaStepReport {
        /// Meta-iterations done, this one included.
        iteration: u64,
        /// Mean query loss after adaptation (the meta-objective before the step).
        query_loss: f64,
        /// Mean support loss before adaptation.
        support_loss: f64,
        /// Norm of the meta-gradient.
        grad_norm: f64,
        /// Tasks in the meta-batch.
        tasks: usize,
    }
    repr(s) format!(
        "MetaStepReport(iteration={}, query_loss={:.6e}, support_loss={:.6e}, grad_norm={:.3e}, tasks={})",
        s.iteration, s.query_loss, s.support_loss, s.grad_norm, s.tasks
    );
}

/// Model-agnostic meta-learning (Finn et al. 2017) with an Adam outer loop, exact second order by
/// default. Each meta-iteration adapts a copy of the weights to each task's support set with
/// `inner_steps` SGD steps of `inner_lr`, and steps the weights along the gradient of the mean
/// query loss after adaptation. Tasks run in parallel; the result does not depend on the number
/// of threads.
///
/// Threads: one Maml serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Maml, or put a lock around a shared one.
///
/// Arguments:
///     mlp: A network of the architecture to meta-train (its weights are not read here).
///     inner_lr: The adaptation learning rate (alpha), >= 0. Default 1e-2.
///     inner_steps: Adaptation steps per task, >= 1. Default 1.
///     order: `MamlOrder` or its name. Default `MamlOrder.SECOND`.
///     loss: A `Loss` or its name. Default MSE.
///     support_size: Samples per support set (K), >= 1. Default 20.
///     query_size: Samples per query set, >= 1. Default 20.
///     tasks_per_batch: Tasks sampled per meta-iteration; 0 takes every task. Default 0.
///     outer_lr: The meta learning rate (beta) of the outer Adam, >= 0. Default 1e-3.
///     seed: Seed of the task and sample sampling. Default 0.
///     threads: Worker threads; 0 uses rayon's global pool. Default 0.
///     consecutive_episode_len: None draws each task's support and query sets at random from
///         its whole pool (the paper's). A number `n` takes the support as `support_size`
///         consecutive rows of one episode and the query as the `query_size` rows after them,
///         the way online adaptation fits the newest samples and is used on the next states;
///         each pool must then be whole episodes of `n` rows in time order, and
///         `n >= support_size + query_size`. Default None.
///
/// Raises:
///     ConfigurationError: If a setting is out of its range or the order or loss is unknown.
#[pyclass(module = "metampc._metampc", name = "Maml")]
pub struct PyMaml {
    inner: Maml,
    arch: Architecture,
}

type SetArrays = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

impl PyMaml {
    fn sets(&self, sets: &Bound<'_, PyAny>) -> PyResult<Vec<SetArrays>> {
        let (n_in, n_out) = (self.arch.input_dim(), self.arch.output_dim());
        let mut out = Vec::new();
        for (i, item) in sets.try_iter()?.enumerate() {
            let item = item?;
            let parts: Vec<Bound<'_, PyAny>> = item.try_iter()?.collect::<PyResult<_>>()?;
            if parts.len() != 4 {
                return Err(bad_input(format!("sets[{i}]: expected (support_x, support_y, query_x, query_y)")));
            }
            let sx = matrix(&parts[0], "support_x", Some(n_in))?;
            let sy = matrix(&parts[1], "support_y", Some(n_out))?;
            expect_rows(&sy, "support_y", sx.rows)?;
            let qx = matrix(&parts[2], "query_x", Some(n_in))?;
            let qy = matrix(&parts[3], "query_y", Some(n_out))?;
            expect_rows(&qy, "query_y", qx.rows)?;
            out.push((sx.data, sy.data, qx.data, qy.data));
        }
        Ok(out)
    }

    fn check(&self, mlp: &PyMlp) -> PyResult<()> {
        if mlp.inner.architecture() != &self.arch {
            return Err(bad_input(format!(
                "mlp: expected architecture {}, got {}",
                self.arch.describe(),
                mlp.inner.architecture().describe()
            )));
        }
        Ok(())
    }
}

fn views(sets: &[SetArrays]) -> Vec<SupportQuery<'_>> {
    sets.iter()
        .map(|(sx, sy, qx, qy)| SupportQuery { support: Samples::new(sx, sy), query: Samples::new(qx, qy) })
        .collect()
}

#[pymethods]
impl PyMaml {
    #[new]
    #[pyo3(signature = (
        mlp, inner_lr = 1e-2, inner_steps = 1, order = None, loss = None, support_size = 20, query_size = 20,
        tasks_per_batch = 0, outer_lr = 1e-3, seed = 0, threads = 0, consecutive_episode_len = None
    ))]
    #[expect(clippy::too_many_arguments, reason = "the keyword arguments of the Python signature")]
    fn new(
        mlp: &Bound<'_, PyMlp>,
        #[pyo3(from_py_with = crate::convert::real)] inner_lr: f64,
        #[pyo3(from_py_with = crate::convert::count)] inner_steps: usize,
        order: Option<&Bound<'_, PyAny>>,
        loss: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::count)] support_size: usize,
        #[pyo3(from_py_with = crate::convert::count)] query_size: usize,
        #[pyo3(from_py_with = crate::convert::count)] tasks_per_batch: usize,
        #[pyo3(from_py_with = crate::convert::real)] outer_lr: f64,
        #[pyo3(from_py_with = crate::convert::seed)] seed: u64,
        #[pyo3(from_py_with = crate::convert::count)] threads: usize,
        #[pyo3(from_py_with = crate::convert::count_or_none)] consecutive_episode_len: Option<usize>,
    ) -> PyResult<Self> {
        let mlp = crate::errors::shared(mlp)?;
        let mlp = &*mlp;
        let config = MamlConfig {
            inner_lr,
            inner_steps,
            order: order.map(order_arg).transpose()?.unwrap_or_default(),
            loss: loss.map(loss_arg).transpose()?.unwrap_or_default(),
            support_size,
            query_size,
            tasks_per_batch,
            outer: AdamConfig::with_lr(outer_lr),
            seed,
            threads,
            split: consecutive_episode_len
                .map_or(TaskSplit::Random, |episode_len| TaskSplit::Consecutive { episode_len }),
        };
        let arch = mlp.inner.architecture().clone();
        Ok(Self { inner: Maml::new(&arch, config).map_err(nn_error)?, arch })
    }

    /// One meta-iteration on task pools: samples the meta-batch and, per task, disjoint support and
    /// query sets of `support_size` and `query_size` rows; steps `mlp` in place.
    ///
    /// Arguments:
    ///     mlp: The network being meta-trained, of the architecture given at construction.
    ///     tasks: `[(x, y), ...]`, per task inputs `(rows, input_dim)` and targets
    ///         `(rows, output_dim)` with at least `support_size + query_size` rows.
    ///
    /// Returns:
    ///     A `MetaStepReport`.
    ///
    /// Raises:
    ///     BadInputError: If the architecture, a shape or a dtype is wrong, a task has too few
    ///         rows, or a value or the meta-gradient is not finite (the weights then stay).
    fn meta_step(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        mlp: &Bound<'_, PyMlp>,
        tasks: &Bound<'_, PyAny>,
    ) -> PyResult<MetaStepReport> {
        crate::errors::with_mut(slf, |this| -> PyResult<MetaStepReport> {
            let mut mlp = crate::errors::exclusive(mlp)?;
            this.check(&mlp)?;
            let (n_in, n_out) = (this.arch.input_dim(), this.arch.output_dim());
            let mut pools = Vec::new();
            for (i, item) in tasks.try_iter()?.enumerate() {
                let item = item?;
                let parts: Vec<Bound<'_, PyAny>> = item.try_iter()?.collect::<PyResult<_>>()?;
                if parts.len() != 2 {
                    return Err(bad_input(format!("tasks[{i}]: expected (x, y)")));
                }
                let x = matrix(&parts[0], "task x", Some(n_in))?;
                let y = matrix(&parts[1], "task y", Some(n_out))?;
                expect_rows(&y, "task y", x.rows)?;
                pools.push((x.data, y.data));
            }
            let samples: Vec<Samples<'_>> = pools.iter().map(|(x, y)| Samples::new(x, y)).collect();
            let inner = &mut this.inner;
            let net = &mut mlp.inner;
            Ok(detach(py, || inner.meta_step(net, &samples))?.map_err(nn_error)?.into())
        })
    }

    /// One meta-iteration on the given support and query sets (no sampling); steps `mlp` in place.
    ///
    /// Arguments:
    ///     mlp: The network being meta-trained, of the architecture given at construction.
    ///     sets: `[(support_x, support_y, query_x, query_y), ...]`, one tuple per task, inputs
    ///         `(rows, input_dim)` and targets `(rows, output_dim)`.
    ///
    /// Returns:
    ///     A `MetaStepReport`.
    ///
    /// Raises:
    ///     BadInputError: If the architecture, a shape or a dtype is wrong, or a value or the
    ///         meta-gradient is not finite (the weights then stay).
    fn meta_step_with_sets(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        mlp: &Bound<'_, PyMlp>,
        sets: &Bound<'_, PyAny>,
    ) -> PyResult<MetaStepReport> {
        crate::errors::with_mut(slf, |this| -> PyResult<MetaStepReport> {
            let mut mlp = crate::errors::exclusive(mlp)?;
            this.check(&mlp)?;
            let data = this.sets(sets)?;
            let sets = views(&data);
            let inner = &mut this.inner;
            let net = &mut mlp.inner;
            Ok(detach(py, || inner.meta_step_with_sets(net, &sets))?.map_err(nn_error)?.into())
        })
    }

    /// The meta-objective and its gradient at `params`, without a step (for checking against
    /// torch or finite differences).
    ///
    /// Arguments:
    ///     params: Flat parameters, shape `(num_params,)`.
    ///     sets: `[(support_x, support_y, query_x, query_y), ...]`, one tuple per task.
    ///
    /// Returns:
    ///     `(mean query loss after adaptation, its gradient (num_params,))`.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
    fn meta_gradient<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        params: &Bound<'py, PyAny>,
        sets: &Bound<'py, PyAny>,
    ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
        crate::errors::with_mut(slf, |this| -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
            let p = vector(params, "params", Some(this.arch.num_params()))?;
            let data = this.sets(sets)?;
            let sets = views(&data);
            let mut grad = vec![0.0; p.len()];
            let inner = &mut this.inner;
            let value = detach(py, || inner.meta_gradient(&p, &sets, &mut grad))?.map_err(nn_error)?;
            Ok((value, to_vector(py, grad)))
        })
    }

    /// Meta-iterations done.
    #[getter]
    fn iteration(slf: &Bound<'_, Self>) -> PyResult<u64> {
        crate::errors::map_ref(slf, |this| -> u64 { this.inner.iteration() })
    }

    /// Forgets the outer optimizer state and restarts the sampling.
    fn reset(slf: &Bound<'_, Self>) -> PyResult<()> {
        crate::errors::map_mut(slf, |this| this.inner.reset())
    }
}

/// Registers the classes of this module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyActivation>()?;
    m.add_class::<PyMamlOrder>()?;
    m.add_class::<PyLoss>()?;
    m.add_class::<PyMlp>()?;
    m.add_class::<PyAdam>()?;
    m.add_class::<PySgd>()?;
    m.add_class::<PyMaml>()?;
    m.add_class::<FitReport>()?;
    m.add_class::<MetaStepReport>()?;
    Ok(())
}
