//! The online adapter: collects labelled samples, fine-tunes the residual network on the newest
//! of them on a schedule, and hands the new weights to the controller.
//!
//! Every update runs `E` full-batch Adam steps on the last `K` samples. The weights and the Adam
//! state persist across updates: they are never reset to the initialization. An update whose
//! loss is not finite, or whose loss on its own batch ends more than `max_loss_ratio` times
//! higher than it started, is discarded: the weights AND the Adam state return to what they
//! were, and the event is counted.
//!
//! In [`UpdateMode::Inline`] the update runs inside the control step that triggers it. In
//! [`UpdateMode::Background`] a worker thread owns the training state; the control loop hands it
//! a snapshot of the newest samples and picks up finished weights at the start of a step. Both
//! hand-offs use `try_lock` on preallocated buffers, so the control loop never waits on the
//! worker (when the lock is momentarily taken, the hand-off moves to the next step) and never
//! allocates. A worker that dies (a panic in training) is not hidden: the next
//! [`Adapter::poll`], [`Adapter::observe`] or [`Adapter::wait_idle`] returns
//! [`AdaptError::WorkerStopped`], and the weights handed over before stay the last good ones.
//!
//! The network, its master weights, Adam's moments and the fine-tuning all compute in `T`
//! (`f64` by default, or `f32`). The samples stay `f64`, as the plant measures them: each update
//! rounds its batch to `T` into buffers allocated once. A sample that `T` cannot hold (a
//! coordinate beyond `f32::MAX`, about 3.4e38, becomes infinite) makes the update
//! [`UpdateOutcome::RejectedNonFinite`] before any step is taken, so no infinity or NaN reaches
//! the weights; for `f64` the rounding is the identity and the check never fires (the samples
//! are finite on entry), so updates are bit for bit those of the `f64`-only adapter.

use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

use metampc_core::{InvalidSetting, Real};
use metampc_dynamics::Dynamics;
use metampc_nn::{Adam, AdamConfig, Architecture, FineTuner, Loss, Mlp, Optimizer, Samples};

use crate::error::{AdaptError, Result, check};
use crate::label::{Labeler, SampleBuffer};

/// When updates run.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum UpdateSchedule {
    /// Every `T_update` seconds (the paper's scheme).
    Period(f64),
    /// Every control step (what the paper's pipeline could not afford).
    EveryStep,
    /// Only when asked, with [`Adapter::update_now`] (offline studies such as the Van der Pol
    /// prediction experiment, which fine-tunes at fixed instants).
    Manual,
}

/// Where updates run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum UpdateMode {
    /// Inside the control step that triggers the update (deterministic).
    #[default]
    Inline,
    /// On a worker thread, while control continues.
    Background,
}

/// Which state a step's residual label is paired with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum LabelPairing {
    /// `([x_k; u_k], label_k)`: the state the input was applied at, as the model is used.
    #[default]
    PreStep,
    /// `([x_{k+1}; u_k], label)` with the label's nominal acceleration also taken at `x_{k+1}`,
    /// as the authors' online code does (docs/protocol.md, "Labels"); for reproducing them.
    PostStep,
}

/// Settings of the [`Adapter`]. Defaults are the paper's cart-pole values.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AdapterConfig {
    /// When updates run (`T_update = 0.2 s`).
    pub schedule: UpdateSchedule,
    /// Adam steps per update (`E = 20`).
    pub epochs: usize,
    /// Samples per update, the newest (`K = 20`).
    pub batch_size: usize,
    /// Samples kept in the ring buffer (at least `K`, at most
    /// [`metampc_core::limits::MAX_COUNT`]).
    pub buffer_capacity: usize,
    /// The fine-tuning optimizer (Adam, `lr = 1e-3`).
    pub optimizer: AdamConfig,
    /// The fine-tuning loss.
    pub loss: Loss,
    /// Inline or background.
    pub mode: UpdateMode,
    /// An update whose final batch loss exceeds this factor times its initial loss is discarded.
    pub max_loss_ratio: f64,
    /// Periodic updates only at whole multiples of the period from the episode's start, once
    /// `K` samples exist (the authors' `i % 25 == 0`: with `K = 32` and 0.5 s the first is at
    /// 1.0 s). False: the first as soon as `K` samples exist and a period has passed (0.66 s),
    /// each next a period after the last.
    #[cfg_attr(feature = "serde", serde(default))]
    pub aligned_to_period: bool,
    /// An update ends at the iterate of its lowest batch loss among its start, its steps and
    /// its end, so it never makes its batch worse
    /// ([`FineTuner::fit_params_keeping_best`](metampc_nn::FineTuner::fit_params_keeping_best)).
    /// For updates at every step, whose batches overlap and are soon fit to the noise floor,
    /// where plain Adam steps make the fit worse and the loss-ratio guard rejects them.
    #[cfg_attr(feature = "serde", serde(default))]
    pub keep_best_iterate: bool,
    /// Which state a label is paired with ([`LabelPairing::PreStep`]).
    #[cfg_attr(feature = "serde", serde(default))]
    pub label_pairing: LabelPairing,
}

impl Default for AdapterConfig {
    fn default() -> Self {
        Self {
            schedule: UpdateSchedule::Period(0.2),
            epochs: 20,
            batch_size: 20,
            buffer_capacity: 200,
            optimizer: AdamConfig::with_lr(1e-3),
            loss: Loss::Mse,
            mode: UpdateMode::Inline,
            max_loss_ratio: 2.0,
            aligned_to_period: false,
            keep_best_iterate: false,
            label_pairing: LabelPairing::PreStep,
        }
    }
}

impl AdapterConfig {
    /// Checks every setting (also done by [`Adapter::new`]).
    pub fn validate(&self) -> Result<()> {
        let bad = |name, reason: String| Err(AdaptError::from(InvalidSetting::new(name, reason)));
        if let UpdateSchedule::Period(t) = self.schedule {
            if !(t.is_finite() && t > 0.0) {
                return bad("schedule", format!("period {t} must be positive"));
            }
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be at least 1".into());
        }
        metampc_core::limits::iterations("epochs", self.epochs)?;
        metampc_core::limits::count("batch_size", self.batch_size)?;
        metampc_core::limits::count("buffer_capacity", self.buffer_capacity)?;
        if self.buffer_capacity < self.batch_size {
            return bad("buffer_capacity", format!("{} is below batch_size {}", self.buffer_capacity, self.batch_size));
        }
        if !(self.max_loss_ratio >= 1.0) {
            return bad("max_loss_ratio", format!("{} must be at least 1", self.max_loss_ratio));
        }
        self.optimizer.validate()?;
        self.loss.validate()?;
        Ok(())
    }
}

/// How an update ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum UpdateOutcome {
    /// The new weights were kept.
    Accepted,
    /// A loss or gradient was not finite; the last good weights were kept.
    RejectedNonFinite,
    /// The batch loss grew by more than the allowed factor; the last good weights were kept.
    RejectedWorse,
}

/// One fine-tuning update.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct UpdateReport {
    /// Loss on the batch before the update.
    pub loss_before: f64,
    /// Loss on the batch after the update.
    pub loss_after: f64,
    /// Samples in the batch.
    pub samples: usize,
    /// Adam steps taken.
    pub epochs: usize,
    /// How it ended.
    pub outcome: UpdateOutcome,
    /// Controller time (s) of the step whose samples it used.
    pub time: f64,
}

/// Counts of the adapter's updates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AdapterStats {
    /// Updates that finished.
    pub updates: u64,
    /// Updates kept.
    pub accepted: u64,
    /// Updates discarded for a non-finite loss or gradient.
    pub rejected_non_finite: u64,
    /// Updates discarded for making the loss worse.
    pub rejected_worse: u64,
    /// Due updates not started because the worker was still busy (background mode).
    pub skipped_busy: u64,
    /// New weights handed to the controller.
    pub weights_delivered: u64,
}

impl AdapterStats {
    fn count(&mut self, report: &UpdateReport) {
        self.updates += 1;
        match report.outcome {
            UpdateOutcome::Accepted => self.accepted += 1,
            UpdateOutcome::RejectedNonFinite => self.rejected_non_finite += 1,
            UpdateOutcome::RejectedWorse => self.rejected_worse += 1,
        }
    }
}

/// The training state: master weights, Adam, and the backup a rejected update restores, all in
/// `T`, with the batch rounded to `T` in buffers of its own.
struct Trainer<T: Real> {
    arch: Architecture,
    params: Vec<T>,
    adam: Adam<T>,
    tuner: FineTuner<T>,
    backup_params: Vec<T>,
    backup_m: Vec<T>,
    backup_v: Vec<T>,
    /// The best iterate of an update ([`AdapterConfig::keep_best_iterate`]; empty if off).
    best: Vec<T>,
    /// The batch's inputs and targets rounded to `T` (`K` samples' worth, allocated once).
    inputs: Vec<T>,
    targets: Vec<T>,
    epochs: usize,
    max_loss_ratio: f64,
}

/// `source` rounded to `T` into the front of `store`; whether every value stayed finite (an
/// `f64` beyond `T`'s range rounds to an infinity).
fn round_into<T: Real>(source: &[f64], store: &mut [T]) -> bool {
    let mut finite = true;
    for (s, &v) in store.iter_mut().zip(source) {
        *s = T::from_f64(v);
        finite &= s.is_finite();
    }
    finite
}

impl<T: Real> Trainer<T> {
    fn new(mlp: &Mlp<T>, config: &AdapterConfig) -> Result<Self> {
        let arch = mlp.architecture();
        let p = arch.num_params();
        Ok(Self {
            arch: arch.clone(),
            params: mlp.params().to_vec(),
            adam: Adam::with_capacity(config.optimizer, p)?,
            tuner: FineTuner::new(arch, config.batch_size, config.loss),
            backup_params: vec![T::ZERO; p],
            backup_m: Vec::with_capacity(p),
            backup_v: Vec::with_capacity(p),
            best: if config.keep_best_iterate { vec![T::ZERO; p] } else { Vec::new() },
            inputs: vec![T::ZERO; config.batch_size * arch.input_dim()],
            targets: vec![T::ZERO; config.batch_size * arch.output_dim()],
            epochs: config.epochs,
            max_loss_ratio: config.max_loss_ratio,
        })
    }

    fn update(&mut self, inputs: &[f64], targets: &[f64], time: f64) -> UpdateReport {
        let samples = inputs.len() / self.arch.input_dim();
        let representable = round_into(inputs, &mut self.inputs[..inputs.len()])
            & round_into(targets, &mut self.targets[..targets.len()]);
        if !representable {
            // Nothing was stepped: the weights and Adam's state are untouched.
            let outcome = UpdateOutcome::RejectedNonFinite;
            return UpdateReport {
                loss_before: f64::NAN,
                loss_after: f64::NAN,
                samples,
                epochs: self.epochs,
                outcome,
                time,
            };
        }
        self.backup_params.copy_from_slice(&self.params);
        let (m, v) = self.adam.moments();
        self.backup_m.clear();
        self.backup_m.extend_from_slice(m);
        self.backup_v.clear();
        self.backup_v.extend_from_slice(v);
        let steps = self.adam.steps();
        let batch = Samples::new(&self.inputs[..inputs.len()], &self.targets[..targets.len()]);
        let fit = if self.best.is_empty() {
            self.tuner.fit_params(&self.arch, &mut self.params, &mut self.adam, batch, self.epochs)
        } else {
            let (params, best) = (&mut self.params, &mut self.best);
            self.tuner.fit_params_keeping_best(&self.arch, params, &mut self.adam, batch, self.epochs, best)
        };
        let (loss_before, loss_after, outcome) = match fit {
            Ok(r) if !(r.loss_before.is_finite() && r.loss_after.is_finite()) => {
                (r.loss_before, r.loss_after, UpdateOutcome::RejectedNonFinite)
            }
            Ok(r) if r.loss_after > self.max_loss_ratio * r.loss_before => {
                (r.loss_before, r.loss_after, UpdateOutcome::RejectedWorse)
            }
            Ok(r) => (r.loss_before, r.loss_after, UpdateOutcome::Accepted),
            Err(_) => (f64::NAN, f64::NAN, UpdateOutcome::RejectedNonFinite),
        };
        if outcome != UpdateOutcome::Accepted {
            self.params.copy_from_slice(&self.backup_params);
            // Before the first accepted update there is no state to go back to.
            if steps == 0 || self.adam.set_state(&self.backup_m, &self.backup_v, steps).is_err() {
                self.adam.reset();
            }
        }
        UpdateReport { loss_before, loss_after, samples, epochs: self.epochs, outcome, time }
    }
}

/// State shared with the background worker (the batch in `f64`, the weights in `T`).
struct Shared<T: Real> {
    job_ready: bool,
    busy: bool,
    job_inputs: Vec<f64>,
    job_targets: Vec<f64>,
    job_samples: usize,
    job_time: f64,
    result: Option<UpdateReport>,
    result_params: Vec<T>,
    shutdown: bool,
    /// Fault injection for tests: the worker panics in the middle of its next job.
    fail_next_job: bool,
}

struct Worker<T: Real> {
    shared: Arc<(Mutex<Shared<T>>, Condvar)>,
    thread: Option<JoinHandle<()>>,
}

impl<T: Real> Worker<T> {
    fn spawn(mut trainer: Trainer<T>, input_dim: usize, target_dim: usize, batch: usize) -> Self {
        let p = trainer.params.len();
        let shared = Arc::new((
            Mutex::new(Shared {
                job_ready: false,
                busy: false,
                job_inputs: vec![0.0; batch * input_dim],
                job_targets: vec![0.0; batch * target_dim],
                job_samples: 0,
                job_time: 0.0,
                result: None,
                result_params: vec![T::ZERO; p],
                shutdown: false,
                fail_next_job: false,
            }),
            Condvar::new(),
        ));
        let theirs = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("metampc-adapter".into())
            .spawn(move || {
                let (mut inputs, mut targets) = (vec![0.0; batch * input_dim], vec![0.0; batch * target_dim]);
                let (lock, cv) = &*theirs;
                loop {
                    let (samples, time, fail) = {
                        let Ok(mut s) = lock.lock() else { return };
                        while !s.job_ready && !s.shutdown {
                            s = match cv.wait(s) {
                                Ok(s) => s,
                                Err(_) => return,
                            };
                        }
                        if s.shutdown {
                            return;
                        }
                        std::mem::swap(&mut inputs, &mut s.job_inputs);
                        std::mem::swap(&mut targets, &mut s.job_targets);
                        s.job_ready = false;
                        s.busy = true;
                        (s.job_samples, s.job_time, std::mem::take(&mut s.fail_next_job))
                    };
                    if fail {
                        panic!("metampc-adapter: fault injected by Adapter::inject_worker_fault");
                    }
                    let report = trainer.update(&inputs[..samples * input_dim], &targets[..samples * target_dim], time);
                    let Ok(mut s) = lock.lock() else { return };
                    if report.outcome == UpdateOutcome::Accepted {
                        s.result_params.copy_from_slice(&trainer.params);
                    }
                    s.result = Some(report);
                    s.busy = false;
                }
            })
            .expect("spawning the adapter thread");
        Self { shared, thread: Some(thread) }
    }

    /// Whether the thread still runs (it only ends by itself when it panicked or its lock was
    /// poisoned; an orderly shutdown happens in `drop`).
    fn alive(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }
}

impl<T: Real> Drop for Worker<T> {
    fn drop(&mut self) {
        if let Ok(mut s) = self.shared.0.lock() {
            s.shutdown = true;
        }
        self.shared.1.notify_all();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

enum Engine<T: Real> {
    Inline(Box<Trainer<T>>),
    Background(Worker<T>),
}

/// What the adapter did in one control step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AdaptationEvent {
    /// New weights were handed to the controller at the start of this step.
    pub weights_arrived: bool,
    /// An update that finished this step: run inline now, or a background one picked up.
    pub update: Option<UpdateReport>,
    /// A background update was started this step.
    pub update_started: bool,
}

/// The online adapter (see the module docs), fine-tuning a network that computes in `T`.
pub struct Adapter<N: Dynamics, T: Real = f64> {
    config: AdapterConfig,
    labeler: Labeler<N>,
    buffer: SampleBuffer,
    n: usize,
    m: usize,
    previous_x: Vec<f64>,
    previous_u: Vec<f64>,
    has_previous: bool,
    label: Vec<f64>,
    batch_inputs: Vec<f64>,
    batch_targets: Vec<f64>,
    steps: u64,
    last_update_step: Option<u64>,
    /// Steps observed since the episode started.
    episode_steps: u64,
    engine: Engine<T>,
    pending: Vec<T>,
    has_pending: bool,
    stats: AdapterStats,
}

impl<N: Dynamics> Adapter<N> {
    /// An adapter that fine-tunes `mlp` (its initial weights) on residual labels of `nominal`'s
    /// `rows`, for control periods of `dt` seconds. An `f64` network; [`Adapter::new_as`] takes
    /// one of either dtype (a separate name, so that `Adapter::new(.., &Mlp::new(..), ..)`
    /// still infers `f64`).
    pub fn new(nominal: N, rows: &[usize], mlp: &Mlp, config: AdapterConfig, dt: f64) -> Result<Self> {
        Self::new_as(nominal, rows, mlp, config, dt)
    }
}

impl<N: Dynamics, T: Real> Adapter<N, T> {
    /// [`Adapter::new`] for a network that computes in `T`; the fine-tuning runs in `T`.
    pub fn new_as(nominal: N, rows: &[usize], mlp: &Mlp<T>, config: AdapterConfig, dt: f64) -> Result<Self> {
        config.validate()?;
        let (n, m) = (nominal.state_dim(), nominal.input_dim());
        let arch = mlp.architecture();
        if arch.input_dim() != n + m || arch.output_dim() != rows.len() {
            return Err(AdaptError::from(InvalidSetting::new(
                "mlp",
                format!("{} does not map [x; u] ({} inputs) to {} residuals", arch.describe(), n + m, rows.len()),
            )));
        }
        let labeler = Labeler::new(nominal, rows, dt)?;
        let r = rows.len();
        metampc_core::limits::elements("buffer_capacity x (inputs + residuals)", &[config.buffer_capacity, n + m + r])?;
        arch.check_batch(config.batch_size)?;
        let trainer = Trainer::new(mlp, &config)?;
        let engine = match config.mode {
            UpdateMode::Inline => Engine::Inline(Box::new(trainer)),
            UpdateMode::Background => Engine::Background(Worker::spawn(trainer, n + m, r, config.batch_size)),
        };
        Ok(Self {
            buffer: SampleBuffer::new(n + m, r, config.buffer_capacity),
            n,
            m,
            previous_x: vec![0.0; n],
            previous_u: vec![0.0; m],
            has_previous: false,
            label: vec![0.0; r],
            batch_inputs: vec![0.0; config.batch_size * (n + m)],
            batch_targets: vec![0.0; config.batch_size * r],
            steps: 0,
            last_update_step: None,
            episode_steps: 0,
            engine,
            pending: vec![T::ZERO; arch.num_params()],
            has_pending: false,
            stats: AdapterStats::default(),
            config,
            labeler,
        })
    }

    /// The settings.
    pub fn config(&self) -> &AdapterConfig {
        &self.config
    }
    /// Update counts.
    pub fn stats(&self) -> &AdapterStats {
        &self.stats
    }
    /// The sample buffer.
    pub fn buffer(&self) -> &SampleBuffer {
        &self.buffer
    }
    /// The labeler (nominal model, rows, period).
    pub fn labeler(&self) -> &Labeler<N> {
        &self.labeler
    }
    /// Controller time in seconds: observed steps times the period.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.labeler.dt()
    }

    /// Starts a new episode: forgets the previous sample (so no label spans two episodes) but
    /// keeps the buffer, the weights and the optimizer state.
    pub fn start_episode(&mut self) {
        self.has_previous = false;
        self.episode_steps = 0;
    }

    /// Starts a new trial on a system seen afresh: forgets every sample and the update schedule
    /// (the first update comes as in a new adapter), but keeps the weights and the optimizer
    /// state. For trials that carry an adapted network from one to the next.
    pub fn start_trial(&mut self) {
        self.start_episode();
        self.buffer.clear();
        self.steps = 0;
        self.last_update_step = None;
    }

    /// Checks for finished work, never waiting on the worker: returns the report of a background
    /// update that finished since the last poll (inline updates are reported by
    /// [`Adapter::observe`] when they run) and, if new weights were accepted, the weights to copy
    /// into the controller's model. Once the background worker has died and nothing it finished
    /// is left to hand over, [`AdaptError::WorkerStopped`].
    pub fn poll(&mut self) -> Result<(Option<UpdateReport>, Option<&[T]>)> {
        let mut finished = None;
        let mut stopped = false;
        if let Engine::Background(worker) = &self.engine {
            match worker.shared.0.try_lock() {
                Ok(mut s) => {
                    if let Some(report) = s.result.take() {
                        if report.outcome == UpdateOutcome::Accepted {
                            self.pending.copy_from_slice(&s.result_params);
                            self.has_pending = true;
                        }
                        finished = Some(report);
                    }
                }
                Err(std::sync::TryLockError::Poisoned(_)) => stopped = true,
                Err(std::sync::TryLockError::WouldBlock) => {}
            }
            stopped |= !worker.alive();
        }
        if let Some(report) = &finished {
            self.stats.count(report);
        }
        if self.has_pending {
            self.has_pending = false;
            self.stats.weights_delivered += 1;
            return Ok((finished, Some(&self.pending)));
        }
        if stopped && finished.is_none() {
            return Err(AdaptError::WorkerStopped);
        }
        Ok((finished, None))
    }

    /// [`AdaptError::WorkerStopped`] if the background worker has died.
    fn check_worker(&self) -> Result<()> {
        match &self.engine {
            Engine::Background(worker) if !worker.alive() || worker.shared.0.is_poisoned() => {
                Err(AdaptError::WorkerStopped)
            }
            _ => Ok(()),
        }
    }

    /// Fault injection for tests: the background worker panics in the middle of its next update,
    /// as a defect in training would make it. Does nothing to an inline adapter.
    #[doc(hidden)]
    pub fn inject_worker_fault(&mut self) {
        if let Engine::Background(worker) = &self.engine {
            if let Ok(mut s) = worker.shared.0.lock() {
                s.fail_next_job = true;
            }
        }
    }

    /// Records that input `u` was applied at measured state `x`: labels the previous step with
    /// `x` as its successor, then runs (inline) or starts (background) an update if one is due.
    /// A dead background worker is [`AdaptError::WorkerStopped`] (nothing is recorded).
    pub fn observe(&mut self, x: &[f64], u: &[f64]) -> Result<AdaptationEvent> {
        check("measured state", x, self.n)?;
        check("input", u, self.m)?;
        self.check_worker()?;
        if self.has_previous {
            let paired = match self.config.label_pairing {
                LabelPairing::PreStep => {
                    self.labeler.label(&self.previous_x, &self.previous_u, x, &mut self.label)?;
                    &self.previous_x
                }
                LabelPairing::PostStep => {
                    self.labeler.label_post_step(&self.previous_x, &self.previous_u, x, &mut self.label)?;
                    x
                }
            };
            if self.label.iter().all(|v| v.is_finite()) {
                self.buffer.push(paired, &self.previous_u, &self.label);
            }
        }
        self.previous_x.copy_from_slice(x);
        self.previous_u.copy_from_slice(u);
        self.has_previous = true;
        self.steps += 1;
        self.episode_steps += 1;
        let mut event = AdaptationEvent::default();
        if self.due() {
            self.start_update(&mut event);
        }
        Ok(event)
    }

    /// Runs (inline) or starts (background) an update on the newest `K` samples now, whatever
    /// the schedule; does nothing until `K` samples exist.
    pub fn update_now(&mut self) -> AdaptationEvent {
        let mut event = AdaptationEvent::default();
        if self.buffer.len() >= self.config.batch_size {
            self.start_update(&mut event);
        }
        event
    }

    fn start_update(&mut self, event: &mut AdaptationEvent) {
        let k = self.buffer.newest(self.config.batch_size, &mut self.batch_inputs, &mut self.batch_targets);
        let (w_in, w_out) = (self.n + self.m, self.label.len());
        let time = self.time();
        match &mut self.engine {
            Engine::Inline(trainer) => {
                let report = trainer.update(&self.batch_inputs[..k * w_in], &self.batch_targets[..k * w_out], time);
                self.stats.count(&report);
                if report.outcome == UpdateOutcome::Accepted {
                    self.pending.copy_from_slice(&trainer.params);
                    self.has_pending = true;
                }
                event.update = Some(report);
                self.last_update_step = Some(self.steps);
            }
            Engine::Background(worker) => {
                let started = match worker.shared.0.try_lock() {
                    Ok(mut s) if !s.busy && !s.job_ready => {
                        s.job_inputs[..k * w_in].copy_from_slice(&self.batch_inputs[..k * w_in]);
                        s.job_targets[..k * w_out].copy_from_slice(&self.batch_targets[..k * w_out]);
                        s.job_samples = k;
                        s.job_time = time;
                        s.job_ready = true;
                        true
                    }
                    _ => false,
                };
                if started {
                    worker.shared.1.notify_one();
                    self.last_update_step = Some(self.steps);
                    event.update_started = true;
                } else {
                    self.stats.skipped_busy += 1;
                }
            }
        }
    }

    fn due(&self) -> bool {
        if self.buffer.len() < self.config.batch_size {
            return false;
        }
        match self.config.schedule {
            UpdateSchedule::EveryStep => true,
            UpdateSchedule::Manual => false,
            UpdateSchedule::Period(period) => {
                let steps_per_update = ((period / self.labeler.dt()).round() as u64).max(1);
                if self.config.aligned_to_period {
                    // The control step just observed is `episode_steps - 1`.
                    return (self.episode_steps - 1) % steps_per_update == 0;
                }
                match self.last_update_step {
                    None => self.steps >= steps_per_update,
                    Some(last) => self.steps - last >= steps_per_update,
                }
            }
        }
    }

    /// Waits until the background worker is idle with no job queued (for tests and orderly
    /// shutdown; never called by the control loop). Inline adapters return at once; a worker
    /// that dies before it is idle is [`AdaptError::WorkerStopped`] instead of a wait forever.
    pub fn wait_idle(&self) -> Result<()> {
        if let Engine::Background(worker) = &self.engine {
            loop {
                match worker.shared.0.lock() {
                    Ok(s) if !s.busy && !s.job_ready => return Ok(()),
                    Ok(_) if !worker.alive() => return Err(AdaptError::WorkerStopped),
                    Ok(_) => {}
                    Err(_) => return Err(AdaptError::WorkerStopped),
                }
                std::thread::sleep(std::time::Duration::from_micros(200));
            }
        }
        Ok(())
    }
}
