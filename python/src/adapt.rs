//! Bindings of online adaptation: `AdapterConfig`, `Adapter`, and `AdaptiveController` in the
//! paper's three variants.

// Enum members are named in Python's UPPER_CASE style.
#![allow(non_camel_case_types, clippy::upper_case_acronyms)]

use std::sync::Mutex;

use metampc::adapt::{
    self as adapt, AdaptationEvent, Adapter, AdapterConfig, AdaptiveController, ControllerSettings, LabelPairing,
    ModelInUse, UpdateMode, UpdateOutcome, UpdateSchedule, Variant,
};
use metampc::dynamics::{Dynamics, MechanicalSystem};
use metampc::nn::AdamConfig;
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::convert::{per_stage, py_bool, to_matrix, to_vector, vector};
use crate::errors::detach;
use crate::errors::{adapt_error, bad_input, config_error, nn_error};
use crate::models::{Model, PyDynamics};
use crate::mpc::{PyOcp, PyQpFailure, PyRtiSettings, PyStepReport};
use crate::nn::{PyLoss, PyMlp};

mirror_enum! {
    /// Where the adapter's updates run (`AdapterConfig.mode`).
    ///
    /// Members:
    ///     INLINE: Inside the control step that triggers it: deterministic, and the step takes the
    ///         update's time. The default.
    ///     BACKGROUND: On a worker thread while control continues; the new weights reach the
    ///         controller at the start of a later step.
    "UpdateMode": PyUpdateMode <=> UpdateMode {
        /// Inside the control step that triggers it (deterministic).
        INLINE = Inline,
        /// On a worker thread while control continues.
        BACKGROUND = Background,
    }
}

mirror_enum! {
    /// Which state an online sample pairs its residual label with (`AdapterConfig.label_pairing`).
    ///
    /// Members:
    ///     PRE_STEP: The state the input was applied at, `([x_k; u_k], label_k)`, as the model is
    ///         used. The default.
    ///     POST_STEP: The measured successor, `([x_{k+1}; u_k], label)`, with the label's nominal
    ///         acceleration also taken at `x_{k+1}`, as the authors' online code does.
    "LabelPairing": PyLabelPairing <=> LabelPairing {
        /// The state the input was applied at.
        PRE_STEP = PreStep,
        /// The measured successor.
        POST_STEP = PostStep,
    }
}

mirror_enum! {
    /// How an update ended (`UpdateReport.outcome`).
    ///
    /// Members:
    ///     ACCEPTED: The new weights were kept.
    ///     REJECTED_NON_FINITE: A loss or gradient was not finite; the last good weights were kept.
    ///     REJECTED_WORSE: The batch loss grew by more than `max_loss_ratio`; the last good weights
    ///         were kept.
    "UpdateOutcome": PyUpdateOutcome <=> UpdateOutcome {
        /// The new weights were kept.
        ACCEPTED = Accepted,
        /// A loss or gradient was not finite; the last good weights were kept.
        REJECTED_NON_FINITE = RejectedNonFinite,
        /// The batch loss grew by more than `max_loss_ratio`; the last good weights were kept.
        REJECTED_WORSE = RejectedWorse,
    }
}

mirror_enum! {
    /// The three controllers the paper compares.
    ///
    /// Members:
    ///     NOMINAL: Nominal MPC: no residual, no adaptation.
    ///     MLP: Nominal plus a freshly initialized MLP, fine-tuned online.
    ///     META_MLP: Nominal plus the meta-learned MLP, fine-tuned online (the method).
    "Variant": PyVariant <=> Variant {
        /// Nominal MPC, no residual, no adaptation.
        NOMINAL = Nominal,
        /// Nominal plus a freshly initialized MLP, fine-tuned online.
        MLP = Mlp,
        /// Nominal plus the meta-learned MLP, fine-tuned online (the method).
        META_MLP = MetaMlp,
    }
}

/// When the adapter's updates run: `UpdateSchedule.period(seconds)` (the paper's `T_update`),
/// `UpdateSchedule.every_step()` or `UpdateSchedule.manual()` (only `Adapter.update_now`).
#[pyclass(module = "metampc._metampc", name = "UpdateSchedule", frozen, from_py_object)]
#[derive(Clone, Copy)]
pub struct PyUpdateSchedule {
    inner: UpdateSchedule,
}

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

impl crate::convert::FromPy for PyUpdateSchedule {
    fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        obj.extract::<Self>().map_err(Into::into)
    }
}

#[pymethods]
impl PyUpdateSchedule {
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

py_report! {
    /// One fine-tuning update.
    "UpdateReport": PyUpdateReport from adapt::UpdateReport {
        /// Batch loss before the update.
        loss_before: f64,
        /// Batch loss after it.
        loss_after: f64,
        /// Samples in the batch.
        samples: usize,
        /// Adam steps taken.
        epochs: usize,
        /// How it ended.
        outcome: PyUpdateOutcome,
        /// Controller time (s) of the step whose samples it used.
        time: f64,
    }
    repr(s) format!(
        "UpdateReport(loss_before={:.4e}, loss_after={:.4e}, samples={}, accepted={})",
        s.loss_before,
        s.loss_after,
        s.samples,
        py_bool(s.outcome == PyUpdateOutcome::ACCEPTED)
    );
}

py_report! {
    /// What the adapter did in one control step.
    "AdaptationEvent": PyAdaptationEvent {
        /// New weights reached the controller at the start of this step.
        weights_arrived: bool,
        /// An update that finished this step.
        update: Option<PyUpdateReport>,
        /// A background update started this step.
        update_started: bool,
    }
    repr(s) format!(
        "AdaptationEvent(weights_arrived={}, update={}, update_started={})",
        py_bool(s.weights_arrived),
        s.update.map_or("None".into(), |u| u.__repr__()),
        py_bool(s.update_started)
    );
}

impl From<AdaptationEvent> for PyAdaptationEvent {
    fn from(e: AdaptationEvent) -> Self {
        Self { weights_arrived: e.weights_arrived, update: e.update.map(Into::into), update_started: e.update_started }
    }
}

py_report! {
    /// Counts of an adapter's updates.
    "AdapterStats": PyAdapterStats from adapt::AdapterStats {
        /// Updates that finished.
        updates: u64,
        /// Updates kept.
        accepted: u64,
        /// Updates discarded for a non-finite loss or gradient.
        rejected_non_finite: u64,
        /// Updates discarded for making the loss worse.
        rejected_worse: u64,
        /// Due updates not started because the worker was busy.
        skipped_busy: u64,
        /// New weights handed over.
        weights_delivered: u64,
    }
    repr(s) format!(
        "AdapterStats(updates={}, accepted={}, rejected_non_finite={}, rejected_worse={}, skipped_busy={})",
        s.updates, s.accepted, s.rejected_non_finite, s.rejected_worse, s.skipped_busy
    );
}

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
///     mlp: The starting residual network, mapping `[x; u]` to `len(rows)` residuals (copied
///         in).
///     dt: The control period (s), the spacing of the observations, > 0.
///     config: Settings. Default `AdapterConfig()`.
///     rows: State rows the residual corrects. Default the nominal model's velocity rows.
///
/// Raises:
///     ConfigurationError: If `dt` or a setting is out of its range, or `mlp` does not map
///         `state_dim + input_dim` inputs to `len(rows)` outputs.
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
    #[new]
    #[pyo3(signature = (nominal, mlp, dt, config = None, rows = None))]
    fn new(
        nominal: &Bound<'_, PyDynamics>,
        mlp: &Bound<'_, PyMlp>,
        #[pyo3(from_py_with = crate::convert::real)] dt: f64,
        config: Option<PyAdapterConfig>,
        #[pyo3(from_py_with = crate::convert::counts_or_none)] rows: Option<Vec<usize>>,
    ) -> PyResult<Self> {
        let nominal = crate::errors::shared(nominal)?;
        let nominal = &*nominal;
        let mlp = crate::errors::shared(mlp)?;
        let mlp = &*mlp;
        let model = nominal.model.clone();
        let rows = rows.unwrap_or_else(|| model.velocity_rows().to_vec());
        let (n, m) = (model.state_dim(), model.input_dim());
        let config = config.map_or_else(AdapterConfig::default, |c| c.inner);
        let inner = Adapter::new(model, &rows, &mlp.inner, config, dt).map_err(adapt_error)?;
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

mirror_enum! {
    /// Which model produced a control step's input (`ControlReport.model`).
    ///
    /// Members:
    ///     LEARNED: The nominal model plus the residual network.
    ///     NOMINAL: The nominal model alone: the nominal variant, or a learned one that degraded
    ///         after its own model failed (until new weights arrive).
    "ModelInUse": PyModelInUse <=> ModelInUse {
        /// The learned model.
        LEARNED = Learned,
        /// The nominal model.
        NOMINAL = Nominal,
    }
}

py_report! {
    /// What one step of an `AdaptiveController` did.
    "ControlReport": PyControlReport {
        /// The MPC step that produced the input.
        mpc: PyStepReport,
        /// The adaptation.
        adaptation: PyAdaptationEvent,
        /// The model of that MPC step.
        model: PyModelInUse,
        /// Why the learned model's step failed, when this step degraded to the nominal model.
        learned_failure: Option<PyQpFailure>,
    }
    repr(s) format!("ControlReport(mpc={}, adaptation={})", s.mpc.__repr__(), s.adaptation.__repr__());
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
///     mlp: The starting residual network, mapping `[x; u]` to the nominal model's velocity
///         rows (copied in).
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
        let nominal = crate::errors::shared(nominal)?;
        let nominal = &*nominal;
        let mlp = crate::errors::shared(mlp)?;
        let mlp = &*mlp;
        let settings = ControllerSettings {
            adapter: adapter.map_or_else(AdapterConfig::default, |c| c.inner),
            rti: settings.unwrap_or_default().inner,
            control_period,
            nominal_fallback,
        };
        let inner = AdaptiveController::new(
            variant.into(),
            ocp.inner.clone(),
            nominal.model.clone(),
            mlp.inner.clone(),
            settings,
        )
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
            let xv = vector(x, "x", Some(this.n))?;
            let array = match out {
                Some(o) if o.len() == this.m => o,
                Some(o) => return Err(bad_input(format!("out: expected shape ({},), got ({},)", this.m, o.len()))),
                None => PyArray1::zeros(py, this.m, false),
            };
            let report = {
                let mut rw = array.try_readwrite().map_err(|e| bad_input(format!("out: {e}")))?;
                let u = rw.as_slice_mut().map_err(|_| bad_input("out: expected a contiguous array"))?;
                let controller = this.controller();
                detach(py, || controller.step(&xv, u))?.map_err(adapt_error)?
            };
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
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let (n, m, h) = (this.n, this.m, this.horizon);
            let x = per_stage(x_ref, h + 1, n, "x_ref")?;
            let u = u_ref.map(|u| per_stage(u, h, m, "u_ref")).transpose()?;
            let solver = this.controller().solver_mut();
            solver.set_state_reference(&x).map_err(crate::errors::mpc_error)?;
            if let Some(u) = u {
                solver.set_input_reference(&u).map_err(crate::errors::mpc_error)?;
            }
            Ok(())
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

/// Registers the classes of this module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyUpdateMode>()?;
    m.add_class::<PyLabelPairing>()?;
    m.add_class::<PyUpdateOutcome>()?;
    m.add_class::<PyVariant>()?;
    m.add_class::<PyUpdateSchedule>()?;
    m.add_class::<PyAdamConfig>()?;
    m.add_class::<PyAdapterConfig>()?;
    m.add_class::<PyUpdateReport>()?;
    m.add_class::<PyAdaptationEvent>()?;
    m.add_class::<PyAdapterStats>()?;
    m.add_class::<PyAdapter>()?;
    m.add_class::<PyControlReport>()?;
    m.add_class::<PyModelInUse>()?;
    m.add_class::<PyAdaptiveController>()?;
    Ok(())
}
