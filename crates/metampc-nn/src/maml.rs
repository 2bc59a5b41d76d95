//! Model-agnostic meta-learning (MAML, Finn et al. 2017) for regression.
//!
//! For tasks `i` with support set `S_i` and query set `Q_i`, the inner loop takes `J >= 1` SGD
//! steps from the meta-parameters, `theta_0 = theta`, `theta_{j+1} = theta_j - alpha grad L_S(theta_j)`,
//! and the meta-objective is `F(theta) = mean_i L_Q(theta_J^i)`. Its exact gradient follows by
//! backpropagating through the inner steps:
//!
//! `lambda_J = grad L_Q(theta_J)`, `lambda_j = lambda_{j+1} - alpha H_S(theta_j) lambda_{j+1}`,
//! `grad F = mean_i lambda_0^i`,
//!
//! where `H_S(theta_j) lambda` is a Hessian-vector product computed exactly by the R-operator
//! (see [`crate::mlp`]); first-order MAML drops the Hessian terms (`grad F ~ mean_i lambda_J^i`).
//! The meta-parameters are then updated by Adam with learning rate `beta`.
//!
//! Each task of a meta-batch is computed in its own preallocated slot, in parallel on rayon's
//! pool; the per-task gradients are then summed in task order, so results are bitwise identical
//! whatever the thread count. Random choices (which tasks, which disjoint K + K split of each
//! task's samples) come from streams named by (seed, iteration, slot), not by threads.
//!
//! A task's split is random over its whole pool by default, as in the paper. Online adaptation
//! sees something else: it fits the K newest samples of one trajectory and is then used on the
//! states that follow. [`TaskSplit::Consecutive`] meta-trains for that case: the support is K
//! consecutive samples of one episode, the query the K after them.

use metampc_core::Rng;
use metampc_core::{InvalidSetting, NonFinite, Real, limits};
use rayon::prelude::*;

use crate::error::{NnError, Result, Shape, check_finite};
use crate::finetune::Samples;
use crate::loss::Loss;
use crate::mlp::{Architecture, Mlp, Workspace};
use crate::optim::{Adam, AdamConfig, Optimizer};
use crate::simd::{Kernel, active_path, run_on};

/// One task's explicit support and query sets.
#[derive(Clone, Copy, Debug)]
pub struct SupportQuery<'a, T = f64> {
    /// Samples of the inner (adaptation) steps.
    pub support: Samples<'a, T>,
    /// Samples of the outer (meta) loss.
    pub query: Samples<'a, T>,
}

/// Whether the meta-gradient differentiates through the inner gradient.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MamlOrder {
    /// Exact: Hessian-vector products through the network.
    #[default]
    Second,
    /// First-order approximation (FOMAML): the query gradient at the adapted weights.
    First,
}

/// Settings of [`Maml`]. Defaults follow the paper's Table I (Van der Pol) except `K`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MamlConfig {
    /// Inner-loop SGD learning rate (alpha).
    pub inner_lr: f64,
    /// Inner SGD steps per task (at least 1).
    pub inner_steps: usize,
    /// Second-order (exact) or first-order meta-gradient.
    pub order: MamlOrder,
    /// Loss of both loops.
    pub loss: Loss,
    /// Support samples per task (K).
    pub support_size: usize,
    /// Query samples per task (K).
    pub query_size: usize,
    /// Tasks per meta-batch; 0 means every task each iteration.
    pub tasks_per_batch: usize,
    /// Outer optimizer (its `lr` is the meta learning rate beta).
    pub outer: AdamConfig,
    /// Seed of the task and split sampling.
    pub seed: u64,
    /// Threads for the tasks of a meta-batch: 0 uses rayon's global pool, 1 runs in the calling
    /// thread, n > 1 a dedicated pool of n threads. The results do not depend on it.
    pub threads: usize,
    /// How each task's support and query samples are drawn from its pool.
    pub split: TaskSplit,
}

/// How a task's support and query samples are drawn from its pool of samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum TaskSplit {
    /// A random disjoint split of the whole pool (the paper's).
    #[default]
    Random,
    /// The support is `support_size` consecutive samples and the query the `query_size` samples
    /// right after them, all inside one episode at a random place. The pool must be whole
    /// episodes of `episode_len` samples each, in time order. This is what online adaptation
    /// meets: a fit to the newest samples, used on the states that come next.
    Consecutive {
        /// Samples per episode.
        episode_len: usize,
    },
}

impl Default for MamlConfig {
    fn default() -> Self {
        Self {
            inner_lr: 1e-2,
            inner_steps: 1,
            order: MamlOrder::Second,
            loss: Loss::Mse,
            support_size: 20,
            query_size: 20,
            tasks_per_batch: 0,
            outer: AdamConfig::with_lr(1e-3),
            seed: 0,
            threads: 0,
            split: TaskSplit::Random,
        }
    }
}

impl MamlConfig {
    /// Checks every setting.
    pub fn validate(&self) -> Result<()> {
        if !(self.inner_lr.is_finite() && self.inner_lr >= 0.0) {
            return Err(NnError::from(InvalidSetting::value(
                "inner_lr",
                self.inner_lr.to_string(),
                "must be finite and >= 0",
            )));
        }
        if self.inner_steps == 0 {
            return Err(NnError::from(InvalidSetting::value("inner_steps", "0", "must be at least 1")));
        }
        limits::iterations("inner_steps", self.inner_steps)?;
        limits::count("support_size", self.support_size)?;
        limits::count("query_size", self.query_size)?;
        limits::count("tasks_per_batch", self.tasks_per_batch)?;
        limits::threads("threads", self.threads)?;
        if self.support_size == 0 || self.query_size == 0 {
            return Err(NnError::from(InvalidSetting::value(
                "support_size/query_size",
                format!("{}/{}", self.support_size, self.query_size),
                "must be at least 1",
            )));
        }
        if let TaskSplit::Consecutive { episode_len } = self.split {
            if episode_len < self.support_size + self.query_size {
                return Err(NnError::from(InvalidSetting::value(
                    "split.episode_len",
                    episode_len.to_string(),
                    "must hold support_size + query_size consecutive samples",
                )));
            }
        }
        self.loss.validate()?;
        self.outer.validate()
    }
}

/// What one meta-step did (as `f64` whatever the network's dtype: exact).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MetaStepReport {
    /// Meta-iterations done, this one included.
    pub iteration: u64,
    /// Mean query loss after adaptation: the meta-objective at the old meta-parameters.
    pub query_loss: f64,
    /// Mean support loss before adaptation.
    pub support_loss: f64,
    /// Euclidean norm of the meta-gradient.
    pub grad_norm: f64,
    /// Tasks in the meta-batch.
    pub tasks: usize,
}

/// A task's support and query samples gathered into contiguous buffers.
#[derive(Clone, Debug)]
struct Split<T> {
    support_x: Vec<T>,
    support_y: Vec<T>,
    query_x: Vec<T>,
    query_y: Vec<T>,
    index_scratch: Vec<usize>,
    picked: Vec<usize>,
    non_finite: bool,
}

impl<T: Real> Default for Split<T> {
    fn default() -> Self {
        Self {
            support_x: Vec::new(),
            support_y: Vec::new(),
            query_x: Vec::new(),
            query_y: Vec::new(),
            index_scratch: Vec::new(),
            picked: Vec::new(),
            non_finite: false,
        }
    }
}

impl<T: Real> Split<T> {
    /// Draws a disjoint support/query split of `task` (`n` samples) and gathers it.
    fn draw(
        &mut self,
        arch: &Architecture,
        task: Samples<'_, T>,
        n: usize,
        (ks, kq): (usize, usize),
        how: TaskSplit,
        rng: &mut Rng,
    ) {
        let (n_in, n_out) = (arch.input_dim(), arch.output_dim());
        self.picked.resize(ks + kq, 0);
        match how {
            TaskSplit::Random => {
                self.index_scratch.resize(n, 0);
                rng.sample_distinct(n, ks + kq, &mut self.index_scratch, &mut self.picked);
            }
            TaskSplit::Consecutive { episode_len } => {
                // Checked before: `n` is whole episodes (`meta_step`), each of at least `ks + kq` (`validate`).
                let episode = rng.below((n / episode_len) as u64) as usize;
                let start = episode * episode_len + rng.below((episode_len - ks - kq + 1) as u64) as usize;
                for (i, p) in self.picked.iter_mut().enumerate() {
                    *p = start + i;
                }
            }
        }
        let gather = |idx: &[usize], x: &mut Vec<T>, y: &mut Vec<T>| {
            x.clear();
            y.clear();
            for &i in idx {
                x.extend_from_slice(&task.inputs[i * n_in..(i + 1) * n_in]);
                y.extend_from_slice(&task.targets[i * n_out..(i + 1) * n_out]);
            }
        };
        gather(&self.picked[..ks], &mut self.support_x, &mut self.support_y);
        gather(&self.picked[ks..], &mut self.query_x, &mut self.query_y);
        self.non_finite = [&self.support_x, &self.support_y, &self.query_x, &self.query_y]
            .iter()
            .any(|v| v.iter().any(|x| !x.is_finite()));
    }

    fn sets(&self) -> SupportQuery<'_, T> {
        SupportQuery {
            support: Samples::new(&self.support_x, &self.support_y),
            query: Samples::new(&self.query_x, &self.query_y),
        }
    }
}

/// One task's buffers for the inner and outer passes.
#[derive(Clone, Debug)]
struct TaskState<T: Real> {
    support_ws: Workspace<T>,
    query_ws: Workspace<T>,
    trajectory: Vec<T>,
    grad: Vec<T>,
    scratch: Vec<T>,
    support_loss: T,
    query_loss: T,
}

impl<T: Real> TaskState<T> {
    fn new(arch: &Architecture, cfg: &MamlConfig, support_cap: usize, query_cap: usize) -> Self {
        let p = arch.num_params();
        Self {
            support_ws: Workspace::new(arch, support_cap),
            query_ws: Workspace::new(arch, query_cap),
            trajectory: vec![T::ZERO; cfg.inner_steps * p],
            grad: vec![T::ZERO; p],
            scratch: vec![T::ZERO; p],
            support_loss: T::ZERO,
            query_loss: T::ZERO,
        }
    }

    fn fits(&self, support: usize, query: usize) -> bool {
        self.support_ws.capacity() >= support && self.query_ws.capacity() >= query
    }

    /// Meta-gradient of this task at `theta` into `self.grad` (see the module docs).
    fn meta_gradient(&mut self, arch: &Architecture, cfg: &MamlConfig, theta: &[T], sq: SupportQuery<'_, T>) {
        let p = arch.num_params();
        let inner_lr = T::from_f64(cfg.inner_lr);
        let ks = sq.support.inputs.len() / arch.input_dim();
        let kq = sq.query.inputs.len() / arch.input_dim();
        let steps = cfg.inner_steps;
        // `trajectory` holds theta_1 .. theta_steps; theta_0 is `theta` itself (no copy).
        for j in 0..steps {
            let (done, next) = self.trajectory.split_at_mut(j * p);
            let current = if j == 0 { theta } else { &done[(j - 1) * p..] };
            let loss = arch.loss_and_gradient_unchecked(
                current,
                &mut self.support_ws,
                sq.support.inputs,
                sq.support.targets,
                ks,
                cfg.loss,
                &mut self.scratch,
            );
            if j == 0 {
                self.support_loss = loss;
            }
            let step = Descend { out: &mut next[..p], base: Some(current), direction: &self.scratch, lr: inner_lr };
            run_on(active_path(), step);
        }
        let adapted = &self.trajectory[(steps - 1) * p..];
        self.query_loss = arch.loss_and_gradient_unchecked(
            adapted,
            &mut self.query_ws,
            sq.query.inputs,
            sq.query.targets,
            kq,
            cfg.loss,
            &mut self.grad,
        );
        if cfg.order == MamlOrder::First {
            return;
        }
        for j in (0..steps).rev() {
            let theta_j = if j == 0 { theta } else { &self.trajectory[(j - 1) * p..j * p] };
            if j + 1 != steps {
                // The support workspace holds the passes at theta_{steps-1}; recompute at theta_j.
                arch.loss_and_gradient_unchecked(
                    theta_j,
                    &mut self.support_ws,
                    sq.support.inputs,
                    sq.support.targets,
                    ks,
                    cfg.loss,
                    &mut self.scratch,
                );
            }
            arch.hvp_after_gradient(
                theta_j,
                &mut self.support_ws,
                sq.support.targets,
                ks,
                cfg.loss,
                &self.grad,
                &mut self.scratch,
            );
            run_on(active_path(), Descend { out: &mut self.grad, base: None, direction: &self.scratch, lr: inner_lr });
        }
    }
}

/// `out = base - lr direction` entry by entry (`base` is `out` itself when `None`): the inner
/// step and the backward sweep's correction. The element-wise passes over the weights run on the
/// active instruction set (in baseline code they took about a tenth of a float32 MAML step on
/// AVX-512); each entry is one multiply and one subtract, as in scalar code, so the bits are the
/// same on every path.
struct Descend<'a, T> {
    out: &'a mut [T],
    base: Option<&'a [T]>,
    direction: &'a [T],
    lr: T,
}

impl<T: Real> Kernel for Descend<'_, T> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let Self { out, base, direction, lr } = self;
        match base {
            Some(base) => {
                for ((o, &b), &d) in out.iter_mut().zip(base).zip(direction) {
                    *o = b - lr * d;
                }
            }
            None => {
                for (o, &d) in out.iter_mut().zip(direction) {
                    *o -= lr * d;
                }
            }
        }
    }
}

/// `sum += term` entry by entry (the meta-gradient's sum over tasks, in task order).
struct Accumulate<'a, T> {
    sum: &'a mut [T],
    term: &'a [T],
}

impl<T: Real> Kernel for Accumulate<'_, T> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        for (s, &t) in self.sum.iter_mut().zip(self.term) {
            *s += t;
        }
    }
}

/// `values *= factor` entry by entry.
struct Scale<'a, T> {
    values: &'a mut [T],
    factor: T,
}

impl<T: Real> Kernel for Scale<'_, T> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        for v in self.values.iter_mut() {
            *v *= self.factor;
        }
    }
}

/// Per-task buffers, built once and reused every iteration.
#[derive(Clone, Debug)]
struct TaskSlot<T: Real> {
    split: Split<T>,
    state: TaskState<T>,
}

/// Runs `work` on every slot, sequentially or on rayon's pool; the work of a slot never depends
/// on which thread runs it.
fn run_slots<T: Real, F>(slots: &mut [TaskSlot<T>], pool: Option<&rayon::ThreadPool>, threads: usize, work: F)
where
    F: Fn((usize, &mut TaskSlot<T>)) + Sync + Send,
{
    match (pool, threads) {
        (_, 1) => slots.iter_mut().enumerate().for_each(work),
        (Some(pool), _) => pool.install(|| slots.par_iter_mut().enumerate().for_each(work)),
        (None, _) => slots.par_iter_mut().enumerate().for_each(work),
    }
}

/// A MAML meta-learner: the outer Adam state, the sampling stream and per-task buffers.
#[derive(Debug)]
pub struct Maml<T: Real = f64> {
    config: MamlConfig,
    arch: Architecture,
    outer: Adam<T>,
    slots: Vec<TaskSlot<T>>,
    meta_grad: Vec<T>,
    iteration: u64,
    pool: Option<rayon::ThreadPool>,
}

impl<T: Real> Maml<T> {
    /// A meta-learner for networks of architecture `arch`. Allocates the buffers of a full
    /// meta-batch up front.
    pub fn new(arch: &Architecture, config: MamlConfig) -> Result<Self> {
        config.validate()?;
        // What the meta-batch's slots allocate up front: inner trajectories and workspaces.
        let p = arch.num_params();
        limits::elements(
            "tasks_per_batch x inner_steps x parameters",
            &[config.tasks_per_batch, config.inner_steps, p],
        )?;
        limits::elements("tasks_per_batch x parameters", &[config.tasks_per_batch.max(1), 3 * p])?;
        let widest = arch.sizes().iter().copied().max().unwrap_or(1);
        let samples = config.support_size + config.query_size;
        limits::elements(
            "tasks_per_batch x (support + query) x widest layer",
            &[config.tasks_per_batch.max(1), samples, widest],
        )?;
        arch.check_batch(config.support_size.max(config.query_size))?;
        let pool = if config.threads > 1 {
            Some(rayon::ThreadPoolBuilder::new().num_threads(config.threads).build().map_err(|_| {
                NnError::from(InvalidSetting::value(
                    "threads",
                    config.threads.to_string(),
                    "the thread pool could not be built",
                ))
            })?)
        } else {
            None
        };
        let slots = (0..config.tasks_per_batch)
            .map(|_| TaskSlot {
                split: Split::default(),
                state: TaskState::new(arch, &config, config.support_size, config.query_size),
            })
            .collect();
        Ok(Self {
            config,
            arch: arch.clone(),
            outer: Adam::with_capacity(config.outer, arch.num_params())?,
            slots,
            meta_grad: vec![T::ZERO; arch.num_params()],
            iteration: 0,
            pool,
        })
    }

    /// The settings.
    pub fn config(&self) -> &MamlConfig {
        &self.config
    }
    /// Meta-iterations done.
    pub fn iteration(&self) -> u64 {
        self.iteration
    }
    /// The meta-gradient of the last step.
    pub fn last_meta_gradient(&self) -> &[T] {
        &self.meta_grad
    }
    /// The outer optimizer (its moments and step count).
    pub fn outer_optimizer(&self) -> &Adam<T> {
        &self.outer
    }
    /// Continues a run from a saved state: after `iteration` meta-iterations, with the outer
    /// Adam's moments and step count. The task sampling is a function of the seed and the
    /// iteration, so the next `meta_step` from the same weights is the one the saved run would
    /// have taken.
    pub fn resume(&mut self, iteration: u64, exp_avg: &[T], exp_avg_sq: &[T], adam_steps: u64) -> Result<()> {
        let p = self.arch.num_params();
        if exp_avg.len() != p {
            return Err(NnError::ShapeMismatch {
                what: "exp_avg",
                expected: Shape(vec![p]),
                actual: Shape(vec![exp_avg.len()]),
            });
        }
        self.outer.set_state(exp_avg, exp_avg_sq, adam_steps)?;
        self.iteration = iteration;
        Ok(())
    }

    /// Forgets the outer Adam state and restarts the iteration count (and thus the sampling).
    pub fn reset(&mut self) {
        self.outer.reset();
        self.iteration = 0;
    }

    fn check_mlp(&self, mlp: &Mlp<T>) -> Result<()> {
        if mlp.architecture() != &self.arch {
            return Err(NnError::ArchitectureMismatch {
                expected: self.arch.describe(),
                actual: mlp.architecture().describe(),
            });
        }
        Ok(())
    }

    /// Makes sure `count` slots exist with room for the given set sizes (allocates only when a
    /// meta-batch is larger than any before).
    fn ensure_slots(&mut self, count: usize, support: usize, query: usize) {
        for slot in self.slots.iter_mut().take(count) {
            if !slot.state.fits(support, query) {
                let (s, q) = (support.max(slot.state.support_ws.capacity()), query.max(slot.state.query_ws.capacity()));
                slot.state = TaskState::new(&self.arch, &self.config, s, q);
            }
        }
        while self.slots.len() < count {
            self.slots.push(TaskSlot {
                split: Split::default(),
                state: TaskState::new(&self.arch, &self.config, support, query),
            });
        }
    }

    /// One meta-iteration over `tasks` (each a pool of samples): picks the meta-batch and each
    /// task's disjoint K + K split at random, computes the meta-gradient and takes an outer Adam
    /// step on `mlp`'s parameters.
    pub fn meta_step(&mut self, mlp: &mut Mlp<T>, tasks: &[Samples<'_, T>]) -> Result<MetaStepReport> {
        self.check_mlp(mlp)?;
        if tasks.is_empty() {
            return Err(NnError::EmptyBatch { what: "meta-batch tasks" });
        }
        let (ks, kq) = (self.config.support_size, self.config.query_size);
        let mut sizes = Vec::with_capacity(tasks.len());
        for (t, task) in tasks.iter().enumerate() {
            let n = task.len_for(&self.arch, "task samples")?;
            if n < ks + kq {
                return Err(NnError::NotEnoughSamples { task: t, needed: ks + kq, available: n });
            }
            if let TaskSplit::Consecutive { episode_len } = self.config.split {
                if n % episode_len != 0 {
                    return Err(NnError::from(InvalidSetting::new(
                        "split.episode_len",
                        format!("task {t} has {n} samples, not whole episodes of {episode_len}"),
                    )));
                }
            }
            sizes.push(n);
        }
        let batch =
            if self.config.tasks_per_batch == 0 { tasks.len() } else { self.config.tasks_per_batch.min(tasks.len()) };
        let mut chosen: Vec<usize> = (0..tasks.len()).collect();
        if batch < tasks.len() {
            let mut rng = Rng::from_stream(self.config.seed, &[self.iteration, u64::MAX]);
            let mut scratch = vec![0; tasks.len()];
            rng.sample_distinct(tasks.len(), batch, &mut scratch, &mut chosen);
            chosen.truncate(batch);
        }
        self.ensure_slots(batch, ks, kq);
        let (arch, config, iteration) = (&self.arch, self.config, self.iteration);
        let theta = mlp.params();
        let work = |(s, slot): (usize, &mut TaskSlot<T>)| {
            let t = chosen[s];
            let mut rng = Rng::from_stream(config.seed, &[iteration, s as u64]);
            slot.split.draw(arch, tasks[t], sizes[t], (ks, kq), config.split, &mut rng);
            if !slot.split.non_finite {
                slot.state.meta_gradient(arch, &config, theta, slot.split.sets());
            }
        };
        run_slots(&mut self.slots[..batch], self.pool.as_ref(), config.threads, work);
        if let Some(s) = self.slots[..batch].iter().position(|slot| slot.split.non_finite) {
            return Err(NnError::from(NonFinite {
                what: "task samples (of the task at this index)",
                index: chosen[s],
            }));
        }
        self.finish_step(mlp, batch)
    }

    /// One meta-iteration with explicit support and query sets (one per task, any sizes): the
    /// deterministic form used to compare against a reference implementation.
    pub fn meta_step_with_sets(&mut self, mlp: &mut Mlp<T>, sets: &[SupportQuery<'_, T>]) -> Result<MetaStepReport> {
        self.check_mlp(mlp)?;
        self.compute_meta_gradient(mlp.params(), sets)?;
        self.finish_step(mlp, sets.len())
    }

    /// The meta-gradient at `params` for explicit sets, without an optimizer step; returns the
    /// mean query loss after adaptation (the meta-objective).
    pub fn meta_gradient(&mut self, params: &[T], sets: &[SupportQuery<'_, T>], grad: &mut [T]) -> Result<f64> {
        self.arch.check_params(params)?;
        self.arch.check_params(grad)?;
        self.compute_meta_gradient(params, sets)?;
        let (query_loss, _) = self.reduce(sets.len());
        grad.copy_from_slice(&self.meta_grad);
        Ok(query_loss)
    }

    /// The meta-objective `mean_i L_Q(theta_J^i)` at `params` (no gradient), e.g. for checks.
    pub fn meta_objective(&self, params: &[T], sets: &[SupportQuery<'_, T>]) -> Result<f64> {
        self.arch.check_params(params)?;
        let mut total = 0.0;
        for set in sets {
            let ks = set.support.len_for(&self.arch, "support")?;
            let kq = set.query.len_for(&self.arch, "query")?;
            let mut ws = Workspace::new(&self.arch, ks.max(kq));
            let mut theta = params.to_vec();
            let mut grad = vec![T::ZERO; params.len()];
            let inner_lr = T::from_f64(self.config.inner_lr);
            for _ in 0..self.config.inner_steps {
                self.arch.loss_and_gradient(
                    &theta,
                    &mut ws,
                    set.support.inputs,
                    set.support.targets,
                    self.config.loss,
                    &mut grad,
                )?;
                for (t, g) in theta.iter_mut().zip(&grad) {
                    *t -= inner_lr * *g;
                }
            }
            total += self.arch.loss(&theta, &mut ws, set.query.inputs, set.query.targets, self.config.loss)?.to_f64();
        }
        Ok(total / sets.len() as f64)
    }

    fn compute_meta_gradient(&mut self, params: &[T], sets: &[SupportQuery<'_, T>]) -> Result<()> {
        if sets.is_empty() {
            return Err(NnError::EmptyBatch { what: "meta-batch tasks" });
        }
        let (mut max_s, mut max_q) = (0, 0);
        for set in sets {
            max_s = max_s.max(set.support.len_for(&self.arch, "support")?);
            max_q = max_q.max(set.query.len_for(&self.arch, "query")?);
            for (what, values) in [
                ("support inputs", set.support.inputs),
                ("support targets", set.support.targets),
                ("query inputs", set.query.inputs),
                ("query targets", set.query.targets),
            ] {
                check_finite(what, values)?;
            }
        }
        check_finite("parameters", params)?;
        self.ensure_slots(sets.len(), max_s, max_q);
        let (arch, config) = (&self.arch, self.config);
        let work = |(s, slot): (usize, &mut TaskSlot<T>)| slot.state.meta_gradient(arch, &config, params, sets[s]);
        run_slots(&mut self.slots[..sets.len()], self.pool.as_ref(), config.threads, work);
        Ok(())
    }

    /// Sums the per-task gradients in task order into `meta_grad`; returns the mean losses.
    fn reduce(&mut self, count: usize) -> (f64, f64) {
        let scale = 1.0 / count as f64;
        let scale_t = T::from_f64(scale);
        self.meta_grad.fill(T::ZERO);
        let (mut query, mut support) = (0.0, 0.0);
        for slot in &self.slots[..count] {
            run_on(active_path(), Accumulate { sum: &mut self.meta_grad, term: &slot.state.grad });
            query += slot.state.query_loss.to_f64();
            support += slot.state.support_loss.to_f64();
        }
        run_on(active_path(), Scale { values: &mut self.meta_grad, factor: scale_t });
        (query * scale, support * scale)
    }

    fn finish_step(&mut self, mlp: &mut Mlp<T>, count: usize) -> Result<MetaStepReport> {
        let (query_loss, support_loss) = self.reduce(count);
        self.outer.step(mlp.params_mut(), &self.meta_grad)?;
        self.iteration += 1;
        let grad_norm = self.meta_grad.iter().map(|g| g.to_f64() * g.to_f64()).sum::<f64>().sqrt();
        Ok(MetaStepReport { iteration: self.iteration, query_loss, support_loss, grad_norm, tasks: count })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_validation() {
        assert!(MamlConfig { inner_steps: 0, ..MamlConfig::default() }.validate().is_err());
        assert!(MamlConfig { support_size: 0, ..MamlConfig::default() }.validate().is_err());
        assert!(MamlConfig { inner_lr: f64::NAN, ..MamlConfig::default() }.validate().is_err());
        assert!(MamlConfig::default().validate().is_ok());
    }
}
