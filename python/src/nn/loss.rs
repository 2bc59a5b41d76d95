//! `Loss`, and the loss arguments that take a `Loss` or its name.

use metampc::nn::Loss;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::convert::{expect_rows, matrix};
use crate::errors::{config_error, nn_error};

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
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            ("mse", "() -> Loss"),
            ("l1", "() -> Loss"),
            ("huber", "(delta: float) -> Loss"),
            ("name", "str"),
            ("__call__", "(predictions: _ArrayLike, targets: _ArrayLike) -> float"),
        ]
    }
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

/// Where a loss is expected, its name is accepted too.
impl crate::stub::StubType for PyLoss {
    fn output() -> String {
        "Loss".into()
    }
    fn input() -> String {
        "_LossLike".into()
    }
}
