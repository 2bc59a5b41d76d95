//! Meta-training data: per task, closed-loop episodes of the plant driven by the nominal MPC,
//! labelled exactly as online (see [`metampc_adapt::Labeler`]).
//!
//! # File format
//!
//! A dataset is one safetensors file (readable with `safetensors.numpy.load_file`):
//! - tensors `task{i:03}.inputs` (`samples x input_dim`, F64; rows `[x_k; u_k]`) and
//!   `task{i:03}.targets` (`samples x target_dim`, F64; the residual accelerations);
//! - metadata `format = "metampc-dataset/2"`, `system`, `input_dim`, `target_dim`, `tasks` (a
//!   JSON array with one description per task, e.g. its physical parameters), `config` (the
//!   collection settings, JSON) and `checksum` (64-bit FNV-1a over the tensors' bytes in task
//!   order, inputs before targets, as 16 hex digits).
//!
//! Reading checks the format, the dimensions against [`metampc_core::limits`], every tensor's
//! dtype and shape, the checksum (a flipped bit fails here) and that every value is finite;
//! version 1 files (no checksum) are refused, so a cache holding one collects it again.

use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use metampc_adapt::{Labeler, Variant};
use metampc_core::derive_seed;
use metampc_core::files::fnv1a;
use metampc_core::interrupt::{Interrupt, Never};
use metampc_dynamics::{Dynamics, MechanicalSystem, VanDerPol, VanDerPolParams};
use metampc_mpc::RtiSettings;
use metampc_sim::tasks::{InitialStateDistribution, Trial};
use metampc_sim::{AnalyticPlant, Plant, PlantSettings};
use rayon::prelude::*;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use crate::closed_loop::{ControllerSpec, build_controller};
use crate::error::{ExperimentError, Result, io_error};
use crate::progress::Progress;
use crate::systems::Robot;

/// Bumped whenever the pipeline changes what it computes in a way the code hashes below do not
/// see, so that old cache entries are not reused.
/// 2: the MPC's QPs without equilibration (the data-collecting controller changed).
pub const PIPELINE_VERSION: u32 = 2;

/// A hash of the code that collects the data (plants, models, MPC, labels, collection),
/// comments left out, made by the build script: a dataset made by other code is not reused.
pub const DATA_CODE: &str = env!("METAMPC_DATA_CODE");

/// Value of the `format` metadata key.
pub const DATASET_FORMAT: &str = "metampc-dataset/2";

/// The samples of one task.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskSamples {
    /// What the task is (e.g. its physical parameters as JSON).
    pub description: String,
    /// Network inputs, row-major `samples x input_dim`.
    pub inputs: Vec<f64>,
    /// Residual targets, row-major `samples x target_dim`.
    pub targets: Vec<f64>,
}

/// A meta-training dataset (see the module docs for the file format).
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// Which system.
    pub system: String,
    /// Width of an input row.
    pub input_dim: usize,
    /// Width of a target row.
    pub target_dim: usize,
    /// One entry per task.
    pub tasks: Vec<TaskSamples>,
    /// The collection settings, JSON.
    pub config: String,
}

impl Dataset {
    /// Samples of task `i`.
    pub fn samples(&self, i: usize) -> usize {
        self.tasks[i].inputs.len() / self.input_dim
    }
    /// Total samples.
    pub fn total_samples(&self) -> usize {
        (0..self.tasks.len()).map(|i| self.samples(i)).sum()
    }

    /// FNV-1a over the dimensions and every value: what the meta-training cache keys on.
    pub fn fingerprint(&self) -> u64 {
        let mut h = metampc_core::files::FNV_OFFSET;
        let mut eat = |bytes: &[u8]| metampc_core::files::fnv1a_extend(&mut h, bytes);
        eat(self.system.as_bytes());
        eat(&(self.input_dim as u64).to_le_bytes());
        eat(&(self.target_dim as u64).to_le_bytes());
        for t in &self.tasks {
            eat(&(t.inputs.len() as u64).to_le_bytes());
            for v in t.inputs.iter().chain(&t.targets) {
                eat(&v.to_le_bytes());
            }
        }
        h
    }

    /// Checks the dimensions (positive, within [`metampc_core::limits::MAX_LAYER_WIDTH`]), that
    /// every task holds whole rows of both and as many of each, and that every value is finite.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: String| Err(ExperimentError::Data(what));
        if self.input_dim == 0 || self.target_dim == 0 {
            return bad(format!("input_dim {} and target_dim {} must be positive", self.input_dim, self.target_dim));
        }
        metampc_core::limits::width("input_dim", self.input_dim)?;
        metampc_core::limits::width("target_dim", self.target_dim)?;
        metampc_core::limits::count("tasks", self.tasks.len())?;
        for (i, t) in self.tasks.iter().enumerate() {
            if t.inputs.len() % self.input_dim != 0 || t.targets.len() % self.target_dim != 0 {
                return bad(format!(
                    "task {i}: the arrays are not whole rows of {} and {}",
                    self.input_dim, self.target_dim
                ));
            }
            if t.inputs.len() / self.input_dim != t.targets.len() / self.target_dim {
                return bad(format!("task {i}: inputs and targets have different row counts"));
            }
            for (what, values) in [("inputs", &t.inputs), ("targets", &t.targets)] {
                if let Some(j) = values.iter().position(|v| !v.is_finite()) {
                    return bad(format!("task {i}: {what}[{j}] = {} is not finite", values[j]));
                }
            }
        }
        Ok(())
    }

    /// Writes the dataset to `path` (atomically, replacing only a regular file: see
    /// [`metampc_core::files::replace_file`]).
    pub fn save(&self, path: &Path) -> Result<()> {
        self.validate()?;
        let le = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let buffers: Vec<(String, Vec<usize>, Vec<u8>)> = self
            .tasks
            .iter()
            .enumerate()
            .flat_map(|(i, t)| {
                let rows = t.inputs.len() / self.input_dim;
                [
                    (format!("task{i:03}.inputs"), vec![rows, self.input_dim], le(&t.inputs)),
                    (format!("task{i:03}.targets"), vec![rows, self.target_dim], le(&t.targets)),
                ]
            })
            .collect();
        let mut checksum = metampc_core::files::FNV_OFFSET;
        for (_, _, bytes) in &buffers {
            metampc_core::files::fnv1a_extend(&mut checksum, bytes);
        }
        let mut views = Vec::with_capacity(buffers.len());
        for (name, shape, bytes) in &buffers {
            views.push((
                name.clone(),
                TensorView::new(Dtype::F64, shape.clone(), bytes).map_err(|e| ExperimentError::Data(e.to_string()))?,
            ));
        }
        let descriptions: Vec<&str> = self.tasks.iter().map(|t| t.description.as_str()).collect();
        let metadata = HashMap::from([
            ("format".to_string(), DATASET_FORMAT.to_string()),
            ("system".to_string(), self.system.clone()),
            ("input_dim".to_string(), self.input_dim.to_string()),
            ("target_dim".to_string(), self.target_dim.to_string()),
            ("tasks".to_string(), serde_json::to_string(&descriptions)?),
            ("config".to_string(), self.config.clone()),
            ("checksum".to_string(), format!("{checksum:016x}")),
        ]);
        let bytes = safetensors::serialize(views, Some(metadata)).map_err(|e| ExperimentError::Data(e.to_string()))?;
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(io_error(parent))?;
        }
        Ok(metampc_core::files::replace_file(path, &bytes)?)
    }

    /// Reads a dataset written by [`Dataset::save`], checking it whole (see the module docs).
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = metampc_core::files::read_file(path)?;
        let bad = |what: String| ExperimentError::Data(format!("{}: {what}", path.display()));
        let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| bad(e.to_string()))?;
        let meta = header.metadata().clone().unwrap_or_default();
        match meta.get("format").map(String::as_str) {
            Some(DATASET_FORMAT) => {}
            Some(other) => return Err(bad(format!("format {other:?} is not {DATASET_FORMAT:?}; collect it again"))),
            None => return Err(bad(format!("not a {DATASET_FORMAT} file"))),
        }
        let get = |k: &str| meta.get(k).cloned().ok_or_else(|| bad(format!("missing metadata `{k}`")));
        let input_dim: usize = get("input_dim")?.parse().map_err(|_| bad("bad input_dim".into()))?;
        let target_dim: usize = get("target_dim")?.parse().map_err(|_| bad("bad target_dim".into()))?;
        if input_dim == 0 || target_dim == 0 {
            return Err(bad(format!("input_dim {input_dim} and target_dim {target_dim} must be positive")));
        }
        metampc_core::limits::width("input_dim", input_dim)?;
        metampc_core::limits::width("target_dim", target_dim)?;
        let stored = get("checksum")?;
        let descriptions: Vec<String> = serde_json::from_str(&get("tasks")?)?;
        let tensors = SafeTensors::deserialize(&bytes).map_err(|e| bad(e.to_string()))?;
        if tensors.len() != 2 * descriptions.len() {
            return Err(bad(format!("{} tensors for {} tasks", tensors.len(), descriptions.len())));
        }
        let mut checksum = metampc_core::files::FNV_OFFSET;
        let mut read = |name: &str, width: usize| -> Result<Vec<f64>> {
            let view = tensors.tensor(name).map_err(|_| bad(format!("missing tensor {name}")))?;
            if view.dtype() != Dtype::F64 || view.shape().len() != 2 || view.shape()[1] != width {
                return Err(bad(format!("tensor {name} has dtype {:?} and shape {:?}", view.dtype(), view.shape())));
            }
            if view.data().len() != view.shape()[0] * width * 8 {
                return Err(bad(format!(
                    "tensor {name} holds {} bytes for shape {:?}",
                    view.data().len(),
                    view.shape()
                )));
            }
            metampc_core::files::fnv1a_extend(&mut checksum, view.data());
            Ok(view
                .data()
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect())
        };
        let mut tasks = Vec::with_capacity(descriptions.len());
        for (i, description) in descriptions.into_iter().enumerate() {
            let inputs = read(&format!("task{i:03}.inputs"), input_dim)?;
            let targets = read(&format!("task{i:03}.targets"), target_dim)?;
            tasks.push(TaskSamples { description, inputs, targets });
        }
        if stored != format!("{checksum:016x}") {
            return Err(bad(format!(
                "checksum mismatch (stored {stored}, computed {checksum:016x}): the file is corrupted"
            )));
        }
        let d = Self { system: get("system")?, input_dim, target_dim, tasks, config: get("config")? };
        d.validate().map_err(|e| bad(e.to_string()))?;
        Ok(d)
    }
}

/// Settings of a robot data collection (docs/protocol.md (experiments)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollectionConfig {
    /// Episodes per task (cart-pole 5, quadrotor 3).
    pub episodes_per_task: usize,
    /// Length of an episode (s).
    pub duration: f64,
    /// Seed of the initial states and noise.
    pub seed: u64,
    /// Measurement noise per state component (empty: none).
    pub noise_std: Vec<f64>,
    /// End an episode once a state component leaves a band (the authors' cart-pole data: the
    /// pole beyond pi/2, so that fallen-pole samples do not fill the tasks near the true plant).
    #[serde(default)]
    pub end_beyond: Option<StateLimit>,
    /// The nominal MPC and the plant that collect the data: the settings of the experiments of
    /// the preset, so that an initialization is trained on the data its controllers produce.
    #[serde(default)]
    pub mpc: CollectionMpc,
}

/// The controller and plant settings of a data collection (each as in
/// [`crate::robots::RobotExperimentConfig`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollectionMpc {
    /// The MPC's settings (warm start, initial plan, QP tolerances).
    pub rti: RtiSettings,
    /// Every stage cost times its interval `dt` (acados' `cost_scaling`).
    pub scale_stage_costs: bool,
    /// Gravity of the plant, the nominal model and the labels (m/s^2).
    pub gravity: f64,
    /// The input reference (none: the robot's hover input under `gravity`).
    pub input_reference: Option<Vec<f64>>,
    /// Physics steps of the plant per control period.
    pub physics_substeps: usize,
    /// With `rti.initial_plan = "guess"`: the state at every node of an episode's first plan,
    /// zero inputs (none: zeros, the authors' data `x_start`).
    pub initial_iterate: Option<Vec<f64>>,
}

impl Default for CollectionMpc {
    fn default() -> Self {
        Self {
            rti: RtiSettings::default(),
            scale_stage_costs: false,
            gravity: metampc_dynamics::GRAVITY,
            input_reference: None,
            physics_substeps: PlantSettings::default().substeps,
            initial_iterate: None,
        }
    }
}

impl CollectionMpc {
    /// The settings of the experiment `e`, for its data (the episodes' first plan: zeros, as the
    /// authors' data scripts start acados).
    pub fn of(e: &crate::robots::RobotExperimentConfig) -> Self {
        Self {
            rti: e.mpc,
            scale_stage_costs: e.scale_stage_costs,
            gravity: e.gravity,
            input_reference: e.protocol.input_reference.clone(),
            physics_substeps: e.physics_substeps,
            initial_iterate: None,
        }
    }

    /// Checks the settings for a robot with `n` states and `m` inputs.
    pub fn validate(&self, n: usize, m: usize) -> Result<()> {
        let bad = |name: &'static str, reason: String| {
            Err(ExperimentError::from(metampc_core::InvalidSetting::new(name, reason)))
        };
        if !(self.gravity.is_finite() && self.gravity > 0.0) {
            return bad("mpc.gravity", format!("{} must be positive", self.gravity));
        }
        if !(1..=100).contains(&self.physics_substeps) {
            return bad("mpc.physics_substeps", format!("{} is not in 1..=100", self.physics_substeps));
        }
        if let Some(u) = &self.input_reference {
            if u.len() != m || !u.iter().all(|v| v.is_finite()) {
                return bad("mpc.input_reference", format!("{} components, expected {m} finite ones", u.len()));
            }
        }
        self.rti.validate()?;
        crate::robots::check_initial_iterate(&self.initial_iterate, self.rti.initial_plan, n)
    }
}

/// `|x[index]| > limit`: where a data episode ends.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateLimit {
    /// The state component.
    pub index: usize,
    /// Its largest magnitude.
    pub limit: f64,
    /// Keep the sample of the step that leaves the band, whose next state is beyond it (the
    /// authors append each sample before they check; the `authors` preset does the same).
    /// Default: the episode ends without it.
    #[serde(default)]
    pub keep_crossing_step: bool,
}

impl StateLimit {
    /// The authors' cart-pole data: the pole angle beyond pi/2 (the crossing step dropped).
    pub fn fallen_pole() -> Self {
        Self { index: 2, limit: std::f64::consts::FRAC_PI_2, keep_crossing_step: false }
    }
}

/// One task of a data collection: the plant's parameters, and a fixed state for the nominal MPC
/// to drive to instead of the robot's own reference (the authors' tracking data: four targets).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CollectionTask<P> {
    /// The plant's parameters.
    pub params: P,
    /// The state to hold, if not the robot's reference.
    pub target: Option<Vec<f64>>,
}

/// Collects a robot dataset: for every task, `episodes_per_task` closed-loop episodes of the
/// rapier plant with the task's parameters, driven by the nominal MPC from the experiment's
/// initial-state distribution; every step becomes a sample labelled against the nominal model.
/// Tasks run in parallel; the result does not depend on the thread count. Each finished task
/// is reported to `progress`.
pub fn collect_robot<R: Robot>(
    robot: &R,
    tasks: &[R::Params],
    config: &CollectionConfig,
    progress: &dyn Progress,
) -> Result<Dataset> {
    let tasks: Vec<CollectionTask<R::Params>> =
        tasks.iter().map(|p| CollectionTask { params: *p, target: None }).collect();
    collect_robot_tasks(robot, &tasks, config, progress)
}

/// [`collect_robot`] with a target per task (a task's description is its parameters, plus its
/// target if it has one).
pub fn collect_robot_tasks<R: Robot>(
    robot: &R,
    tasks: &[CollectionTask<R::Params>],
    config: &CollectionConfig,
    progress: &dyn Progress,
) -> Result<Dataset> {
    let (stage, done) = (format!("data {}", robot.name()), AtomicU64::new(0));
    let nominal = robot.model(&robot.nominal_params())?;
    let (n, m) = (nominal.state_dim(), nominal.input_dim());
    config.validate(n)?;
    metampc_core::limits::count("tasks", tasks.len())?;
    config.mpc.validate(n, m)?;
    let rows = nominal.velocity_rows().to_vec();
    let collected: Vec<Result<TaskSamples>> = tasks
        .par_iter()
        .enumerate()
        .map(|(t, task)| {
            let (mut inputs, mut targets) = (Vec::new(), Vec::new());
            let reference = |time: f64, x_ref: &mut [f64]| match &task.target {
                Some(target) => x_ref.copy_from_slice(target),
                None => robot.reference(time, x_ref),
            };
            for e in 0..config.episodes_per_task {
                progress.interrupt().check()?;
                let trial = Trial::new(derive_seed(config.seed, &[t as u64, e as u64]));
                let x0 = trial.initial_state(&robot.initial_states());
                let params = robot.with_gravity(task.params, config.mpc.gravity);
                let mut plant = robot.trial_plant(&params, &trial, &config.noise_std, config.mpc.physics_substeps)?;
                let out = (&mut inputs, &mut targets);
                let episode =
                    Episode { x0: &x0, duration: config.duration, end_beyond: config.end_beyond, mpc: &config.mpc };
                episode_samples(robot, &reference, plant.as_mut(), episode, &rows, out, progress.interrupt())?;
            }
            let finished = done.fetch_add(1, Ordering::Relaxed) + 1;
            progress.update(&stage, finished, tasks.len() as u64, &[]);
            let description = match &task.target {
                None => serde_json::to_string(&task.params)?,
                Some(_) => serde_json::to_string(task)?,
            };
            Ok(TaskSamples { description, inputs, targets })
        })
        .collect();
    let tasks = collected.into_iter().collect::<Result<Vec<_>>>()?;
    Ok(Dataset {
        system: robot.name().into(),
        input_dim: n + m,
        target_dim: rows.len(),
        tasks,
        config: serde_json::to_string(config)?,
    })
}

/// Where a data episode starts, and when it ends.
struct Episode<'a> {
    x0: &'a [f64],
    duration: f64,
    end_beyond: Option<StateLimit>,
    mpc: &'a CollectionMpc,
}

/// One nominal-MPC episode tracking `reference(t, x_ref)`, its samples appended to
/// `inputs`/`targets`.
fn episode_samples<R: Robot>(
    robot: &R,
    reference: &dyn Fn(f64, &mut [f64]),
    plant: &mut dyn Plant,
    Episode { x0, duration, end_beyond, mpc }: Episode<'_>,
    rows: &[usize],
    (inputs, targets): (&mut Vec<f64>, &mut Vec<f64>),
    interrupt: &dyn Interrupt,
) -> Result<()> {
    let dt = plant.settings().control_period();
    let spec = ControllerSpec {
        variant: Variant::Nominal,
        meta_init: None,
        network_seed: 0,
        adapter: Default::default(),
        rti: mpc.rti,
        scale_stage_costs: mpc.scale_stage_costs,
        gravity: mpc.gravity,
    };
    let mut controller = build_controller(robot, &spec, dt)?;
    let nominal = robot.with_gravity(robot.nominal_params(), mpc.gravity);
    let mut labeler = Labeler::new(robot.model(&nominal)?, rows, dt)?;
    let (n, m) = (plant.state_dim(), plant.input_dim());
    plant.reset(x0)?;
    let mut y = vec![0.0; n];
    plant.measure(&mut y)?;
    let u_ref = mpc.input_reference.clone().unwrap_or_else(|| robot.input_reference_with_gravity(mpc.gravity));
    crate::robots::set_initial_iterate(&mut controller, mpc.rti.initial_plan, &mpc.initial_iterate)?;
    controller.start_episode(&y, &u_ref)?;
    let (horizon, shooting_dt) = (controller.solver().ocp().horizon(), controller.solver().ocp().dt());
    let mut horizon_ref = vec![0.0; (horizon + 1) * n];
    let u_refs: Vec<f64> = (0..horizon).flat_map(|_| u_ref.iter().copied()).collect();
    controller.solver_mut().set_input_reference(&u_refs)?;
    let (mut u, mut label, mut y_next) = (vec![0.0; m], vec![0.0; rows.len()], vec![0.0; n]);
    for k in 0..(duration / dt).round() as usize {
        interrupt.check()?;
        let t = k as f64 * dt;
        for j in 0..=horizon {
            reference(t + j as f64 * shooting_dt, &mut horizon_ref[j * n..(j + 1) * n]);
        }
        controller.solver_mut().set_state_reference(&horizon_ref)?;
        controller.step(&y, &mut u)?;
        let outcome = plant.step(&u)?;
        if !outcome.status.is_running() {
            break;
        }
        plant.measure(&mut y_next)?;
        let crossed = end_beyond.filter(|b| y_next[b.index].abs() > b.limit);
        if crossed.is_some_and(|b| !b.keep_crossing_step) {
            break;
        }
        labeler.label(&y, &u, &y_next, &mut label)?;
        if label.iter().all(|v| v.is_finite()) {
            inputs.extend_from_slice(&y);
            inputs.extend_from_slice(&u);
            targets.extend_from_slice(&label);
        }
        if crossed.is_some() {
            break;
        }
        y.copy_from_slice(&y_next);
    }
    Ok(())
}

/// Settings of the Van der Pol data collection (docs/protocol.md, experiment 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VanDerPolCollection {
    /// The tasks' damping coefficients.
    pub mus: Vec<f64>,
    /// The nominal model's `mu`: labels are residuals against it (0.7; the authors' scripts used
    /// 0.2, which leaves the test system outside the training range).
    pub mu_nominal: f64,
    /// Trajectories per task.
    pub trajectories: usize,
    /// Length of a trajectory (s).
    pub duration: f64,
    /// Sampling period (s).
    pub dt: f64,
    /// Measurement noise on the states the labels come from. Default 0: the samples are
    /// labelled as online, and the online labels of experiment 1 come from noise-free states (as
    /// in the authors' prediction code). Their collection script adds N(0, 0.025^2) here, which
    /// through the backward difference puts noise of about 1.8 on every label.
    pub noise_std: f64,
    /// Seed of the initial states and noise.
    pub seed: u64,
}

impl Default for VanDerPolCollection {
    fn default() -> Self {
        Self {
            mus: (0..=10).map(|i| i as f64 / 10.0).collect(),
            mu_nominal: 0.7,
            trajectories: 1,
            duration: 10.0,
            dt: 0.02,
            noise_std: 0.0,
            seed: 0,
        }
    }
}

/// Collects the Van der Pol dataset: per task `mu`, trajectories from `x0 ~ U(-2, 2)^2`
/// integrated by RK4 at `dt`, measured with noise, labelled against the nominal `mu`.
pub fn collect_van_der_pol(config: &VanDerPolCollection) -> Result<Dataset> {
    collect_van_der_pol_interruptible(config, &Never)
}

/// [`collect_van_der_pol`], stopped with [`ExperimentError::Interrupted`] once `interrupt` is
/// requested (asked every 1024 steps).
pub fn collect_van_der_pol_interruptible(config: &VanDerPolCollection, interrupt: &dyn Interrupt) -> Result<Dataset> {
    config.validate()?;
    let dist = InitialStateDistribution::van_der_pol_training();
    let nominal = VanDerPol::new(VanDerPolParams { mu: config.mu_nominal, with_input: false })?;
    let mut tasks = Vec::with_capacity(config.mus.len());
    for (t, &mu) in config.mus.iter().enumerate() {
        let (mut inputs, mut targets) = (Vec::new(), Vec::new());
        for e in 0..config.trajectories {
            let trial = Trial::new(derive_seed(config.seed, &[t as u64, e as u64]));
            let settings = PlantSettings {
                control_rate: 1.0 / config.dt,
                substeps: 1,
                noise_std: vec![config.noise_std; 2],
                noise_seed: trial.noise_seed(),
                ..PlantSettings::default()
            };
            let mut plant = AnalyticPlant::van_der_pol(mu, settings)?;
            plant.reset(&trial.initial_state(&dist))?;
            let mut labeler = Labeler::new(nominal.clone(), &[1], config.dt)?;
            let (mut y, mut y_next, mut label) = ([0.0; 2], [0.0; 2], [0.0]);
            plant.measure(&mut y)?;
            for k in 0..(config.duration / config.dt).round() as usize {
                if k % 1024 == 0 {
                    interrupt.check()?;
                }
                plant.step(&[])?;
                plant.measure(&mut y_next)?;
                labeler.label(&y, &[], &y_next, &mut label)?;
                inputs.extend_from_slice(&y);
                targets.push(label[0]);
                y = y_next;
            }
        }
        tasks.push(TaskSamples { description: format!("{{\"mu\":{mu}}}"), inputs, targets });
    }
    Ok(Dataset {
        system: "vanderpol".into(),
        input_dim: 2,
        target_dim: 1,
        tasks,
        config: serde_json::to_string(config)?,
    })
}

/// Loads a dataset from `cache_dir` under `key` (and [`PIPELINE_VERSION`] and [`DATA_CODE`]),
/// or builds it with `collect` and stores it. Returns the dataset and whether it came from the
/// cache.
pub fn cached_dataset(
    name: &str,
    key: &str,
    cache_dir: &Path,
    progress: &dyn Progress,
    collect: impl FnOnce() -> Result<Dataset>,
) -> Result<(Dataset, bool)> {
    let versioned = format!("{PIPELINE_VERSION}|{DATA_CODE}|{key}");
    let path = cache_dir.join(format!("{name}-data-{:016x}.safetensors", fnv1a(versioned.as_bytes())));
    if path.exists() {
        match Dataset::load(&path) {
            Ok(d) if d.config == key => {
                progress.message(&format!(
                    "data {name}: cached, loaded {} ({} samples in {} tasks)",
                    path.display(),
                    d.total_samples(),
                    d.tasks.len()
                ));
                return Ok((d, true));
            }
            Ok(_) => progress.message(&format!(
                "warning: data {name}: cache entry {} holds other settings, collecting again",
                path.display()
            )),
            Err(e) => progress.message(&format!("warning: data {name}: cache entry unusable ({e}), collecting again")),
        }
    }
    let started = Instant::now();
    let d = collect()?;
    d.save(&path)?;
    progress.message(&format!(
        "data {name}: collected {} samples in {} tasks in {:.1} s, saved {}",
        d.total_samples(),
        d.tasks.len(),
        started.elapsed().as_secs_f64(),
        path.display()
    ));
    Ok((d, false))
}
