//! `UpdateMode`, `LabelPairing`, `UpdateSchedule` and `AdapterConfig`: the adapter's settings.

// Enum members are named in Python's UPPER_CASE style.
#![allow(non_camel_case_types, clippy::upper_case_acronyms)]

use metampc::adapt::{AdapterConfig, LabelPairing, UpdateMode, UpdateSchedule};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::errors::{adapt_error, config_error};
use crate::nn::{PyAdamConfig, PyLoss};

mirror_enum! {
    /// Where the adapter's updates run (`AdapterConfig.mode`).
    "UpdateMode": PyUpdateMode <=> UpdateMode {
        /// Inside the control step that triggers it: deterministic, and the step takes the
        /// update's time. The default.
        INLINE = Inline,
        /// On a worker thread while control continues; the new weights reach the controller
        /// at the start of a later step.
        BACKGROUND = Background,
    }
}

mirror_enum! {
    /// Which state an online sample pairs its residual label with (`AdapterConfig.label_pairing`).
    "LabelPairing": PyLabelPairing <=> LabelPairing {
        /// The state the input was applied at, `([x_k; u_k], label_k)`, as the model is used.
        /// The default.
        PRE_STEP = PreStep,
        /// The measured successor, `([x_{k+1}; u_k], label)`, with the label's nominal
        /// acceleration also taken at `x_{k+1}`, as the authors' online code does.
        POST_STEP = PostStep,
    }
}

/// When the adapter's updates run: `UpdateSchedule.period(seconds)` (the paper's `T_update`),
/// `UpdateSchedule.every_step()` or `UpdateSchedule.manual()` (only `Adapter.update_now`).
#[pyclass(module = "metampc._metampc", name = "UpdateSchedule", frozen, from_py_object)]
#[derive(Clone, Copy)]
pub struct PyUpdateSchedule {
    inner: UpdateSchedule,
}

argument_class!(PyUpdateSchedule, "UpdateSchedule");

impl From<UpdateSchedule> for PyUpdateSchedule {
    fn from(inner: UpdateSchedule) -> Self {
        Self { inner }
    }
}

impl From<PyUpdateSchedule> for UpdateSchedule {
    fn from(value: PyUpdateSchedule) -> Self {
        value.inner
    }
}

#[pymethods]
impl PyUpdateSchedule {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            ("period", "(seconds: float) -> UpdateSchedule"),
            ("every_step", "() -> UpdateSchedule"),
            ("manual", "() -> UpdateSchedule"),
        ]
    }
    /// An update every `seconds` of controller time (observed steps times the control period),
    /// the first once that much time has passed.
    ///
    /// Arguments:
    ///     seconds: The update period `T_update` (s), > 0.
    ///
    /// Raises:
    ///     ConfigurationError: If `seconds` is not positive and finite.
    #[staticmethod]
    fn period(#[pyo3(from_py_with = crate::convert::real)] seconds: f64) -> PyResult<Self> {
        if !(seconds.is_finite() && seconds > 0.0) {
            return Err(config_error(format!("period: {seconds} must be positive")));
        }
        Ok(Self { inner: UpdateSchedule::Period(seconds) })
    }
    /// At every control step.
    #[staticmethod]
    fn every_step() -> Self {
        Self { inner: UpdateSchedule::EveryStep }
    }
    /// Only when asked.
    #[staticmethod]
    fn manual() -> Self {
        Self { inner: UpdateSchedule::Manual }
    }
    /// Pickling and copying: the constructor and its arguments.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let (py, class) = (slf.py(), slf.get_type());
        Ok(match slf.get().inner {
            UpdateSchedule::Period(t) => (class.getattr("period")?, PyTuple::new(py, [t])?),
            UpdateSchedule::EveryStep => (class.getattr("every_step")?, PyTuple::empty(py)),
            UpdateSchedule::Manual => (class.getattr("manual")?, PyTuple::empty(py)),
        })
    }
    fn __repr__(&self) -> String {
        match self.inner {
            UpdateSchedule::Period(t) => format!("UpdateSchedule.period({t})"),
            UpdateSchedule::EveryStep => "UpdateSchedule.every_step()".into(),
            UpdateSchedule::Manual => "UpdateSchedule.manual()".into(),
        }
    }
}

py_settings! {
    /// Settings of the online adapter. Unset arguments take the Rust defaults, the paper's
    /// cart-pole values.
    ///
    /// Arguments:
    ///     schedule: When updates run. Default `UpdateSchedule.period(0.2)`.
    ///     epochs: Full-batch Adam steps per update. Default 20.
    ///     batch_size: Samples per update, the newest in the buffer, >= 1. Default 20.
    ///     buffer_capacity: Samples kept (a ring buffer), >= `batch_size`. Default 200.
    ///     optimizer: The fine-tuning Adam; its moments persist across updates. Default
    ///         `AdamConfig(lr=1e-3)`.
    ///     loss: The fine-tuning loss, a `Loss` or its name. Default MSE.
    ///     mode: Inline or background. Default `UpdateMode.INLINE`.
    ///     max_loss_ratio: Updates whose final batch loss exceeds this times the initial one are
    ///         discarded, >= 1. Default 2.
    ///     aligned_to_period: Periodic updates only at whole multiples of the period from the
    ///         episode's start (the authors' rule: with K = 32 and 0.5 s the first is at 1.0 s).
    ///         Default False: the first once K samples exist and a period has passed.
    ///     keep_best_iterate: An update ends at the iterate of its lowest batch loss (start, steps,
    ///         end), so it never makes its batch worse. Default False.
    ///     label_pairing: Which state a sample pairs its label with. Default
    ///         `LabelPairing.PRE_STEP`.
    ///
    /// Raises:
    ///     ConfigurationError: If a setting is out of its range or the loss is unknown.
    #[derive(Copy)]
    "AdapterConfig": PyAdapterConfig(AdapterConfig) {
        default: AdapterConfig::default(),
        validate: |s: &AdapterConfig| s.validate().map_err(adapt_error),
        fields {
            /// When updates run.
            schedule: PyUpdateSchedule,
            /// Adam steps per update.
            epochs: usize,
            /// Samples per update (the newest).
            batch_size: usize,
            /// Samples kept.
            buffer_capacity: usize,
            /// The fine-tuning optimizer.
            optimizer: PyAdamConfig,
            /// The fine-tuning loss.
            loss: PyLoss,
            /// Inline or background.
            mode: PyUpdateMode,
            /// Largest accepted ratio of final to initial batch loss.
            max_loss_ratio: f64,
            /// Whether periodic updates keep to the period's grid from the episode's start.
            aligned_to_period: bool,
            /// Whether an update keeps the iterate of its lowest batch loss.
            keep_best_iterate: bool,
            /// Which state a sample pairs its label with.
            label_pairing: PyLabelPairing,
        }
        repr(s) format!(
            "AdapterConfig(schedule={}, epochs={}, batch_size={}, lr={})",
            s.schedule().__repr__(),
            s.inner.epochs,
            s.inner.batch_size,
            s.inner.optimizer.lr
        );
    }
}
