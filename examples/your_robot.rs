//! Your own robot, end to end, in Rust: the planar two-link arm of the tutorial notebook
//! (`python/examples/your_robot.ipynb`), with an unknown payload at the tip and joint friction.
//!
//! - The nominal model (no payload, no friction) implements [`Dynamics`] here, written once over
//!   a forward-mode dual number so that its Jacobians are exact without deriving them by hand.
//! - The task family: payload in `[0, 1.0]` kg, viscous friction in `[0, 0.6]` N m s/rad, Coulomb
//!   friction in `[0, 0.4]` N m; the true arm is the same equations with the task's numbers.
//! - Data: the nominal MPC drives each training task's arm (with torque noise); each control step
//!   is labelled as online, `(v_next - v) / dt - a_nominal(x, u)`.
//! - Meta-training: MAML through `metampc::experiments::metatrain::meta_train` (cached).
//! - The adaptive MPC (nominal, fresh MLP, meta-learned MLP) on unseen tasks: the hold error,
//!   RMS joint error over the last 0.5 s of each 1.5 s target (Adam's step 1e-2: the residuals
//!   are tens of rad/s^2, see the notebook).
//! - An MCAP recording of one MetaMLP episode.
//!
//! The CasADi version of the model is the notebook's; loading CasADi's generated C in Rust is
//! `CompiledModel::from_c_file` (see `tests/integration/compiled_step.rs`).
//!
//! `cargo run --release --example your_robot -- --tasks 40 --iterations 4000`

use std::collections::BTreeMap;
use std::ops::{Add, Div, Mul, Neg, Sub};
use std::path::PathBuf;

use clap::Parser;
use metampc::adapt::{AdapterConfig, AdaptiveController, ControllerSettings, Variant};
use metampc::dynamics::{Dynamics, DynamicsError, MechanicalSystem, Rk4};
use metampc::experiments::dataset::{Dataset, TaskSamples};
use metampc::experiments::metatrain::{MetaTrainingConfig, meta_train};
use metampc::experiments::progress::Bars;
use metampc::mpc::{Ocp, RtiSettings, RtiSolver, SolverStatus};
use metampc::prelude::*;
use metampc::record::Recorder;

#[derive(Parser, Debug)]
#[command(about = "A two-link arm with unknown payload and friction: data, meta-training, adaptive MPC")]
struct Args {
    /// Training tasks.
    #[arg(long, default_value_t = 12)]
    tasks: usize,
    /// Control steps of data per task (50 Hz).
    #[arg(long, default_value_t = 400)]
    steps: usize,
    /// MAML iterations.
    #[arg(long, default_value_t = 1000)]
    iterations: usize,
    /// Unseen test tasks.
    #[arg(long, default_value_t = 4)]
    test_tasks: usize,
    /// Episode length (s).
    #[arg(long, default_value_t = 6.0)]
    seconds: f64,
    /// Cache and output directory.
    #[arg(long, default_value = "results/your_robot_rs")]
    out: PathBuf,
}

const M1: f64 = 1.0;
const M2: f64 = 1.0;
const L1: f64 = 0.5;
const L2: f64 = 0.5;
const G: f64 = 9.81;
const TORQUE: f64 = 25.0;
const DT: f64 = 0.02;
const START: [f64; 4] = [-std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0];

/// A forward-mode dual number `a + b e` with `e^2 = 0`: `f(x + e dx) = f(x) + e f'(x) dx`.
#[derive(Clone, Copy, Debug)]
struct Dual(f64, f64);

impl Add for Dual {
    type Output = Dual;
    fn add(self, o: Dual) -> Dual {
        Dual(self.0 + o.0, self.1 + o.1)
    }
}
impl Sub for Dual {
    type Output = Dual;
    fn sub(self, o: Dual) -> Dual {
        Dual(self.0 - o.0, self.1 - o.1)
    }
}
impl Mul for Dual {
    type Output = Dual;
    fn mul(self, o: Dual) -> Dual {
        Dual(self.0 * o.0, self.1 * o.0 + self.0 * o.1)
    }
}
impl Div for Dual {
    type Output = Dual;
    fn div(self, o: Dual) -> Dual {
        Dual(self.0 / o.0, (self.1 * o.0 - self.0 * o.1) / (o.0 * o.0))
    }
}
impl Neg for Dual {
    type Output = Dual;
    fn neg(self) -> Dual {
        Dual(-self.0, -self.1)
    }
}

/// What the arm's equations need of a number.
trait Scalar:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    fn c(v: f64) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn tanh(self) -> Self;
}
impl Scalar for f64 {
    fn c(v: f64) -> Self {
        v
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
}
impl Scalar for Dual {
    fn c(v: f64) -> Self {
        Dual(v, 0.0)
    }
    fn sin(self) -> Self {
        Dual(self.0.sin(), self.1 * self.0.cos())
    }
    fn cos(self) -> Self {
        Dual(self.0.cos(), -self.1 * self.0.sin())
    }
    fn tanh(self) -> Self {
        let t = self.0.tanh();
        Dual(t, self.1 * (1.0 - t * t))
    }
}

/// The arm's parameters: what a task changes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct ArmTask {
    payload: f64,
    viscous: f64,
    coulomb: f64,
}

/// The two-link arm, state `[q1, q2, q1', q2']`, inputs the joint torques.
#[derive(Clone, Debug)]
struct Arm {
    task: ArmTask,
}

impl Arm {
    /// `xdot = f(x, u)`, the notebook's CasADi expression, over any [`Scalar`].
    fn f<S: Scalar>(&self, x: [S; 4], u: [S; 2]) -> [S; 4] {
        let ArmTask { payload, viscous, coulomb } = self.task;
        let c = S::c;
        let (q1, q2, w1, w2) = (x[0], x[1], x[2], x[3]);
        let m2 = M2 + payload;
        let (lc1, lc2) = (L1 / 2.0, (M2 * L2 / 2.0 + payload * L2) / m2);
        let i1 = M1 * L1 * L1 / 12.0;
        let i2 = M2 * L2 * L2 / 12.0 + M2 * (L2 / 2.0 - lc2).powi(2) + payload * (L2 - lc2).powi(2);
        let (c2, s2) = (q2.cos(), q2.sin());
        let m11 = c(i1 + i2 + M1 * lc1 * lc1 + m2 * (L1 * L1 + lc2 * lc2)) + c(2.0 * m2 * L1 * lc2) * c2;
        let m12 = c(i2 + m2 * lc2 * lc2) + c(m2 * L1 * lc2) * c2;
        let m22 = c(i2 + m2 * lc2 * lc2);
        let h = c(m2 * L1 * lc2) * s2;
        let cor = [-(h * (c(2.0) * w1 * w2 + w2 * w2)), h * w1 * w1];
        let g12 = c(m2 * lc2 * G) * (q1 + q2).cos();
        let grav = [c((M1 * lc1 + m2 * L1) * G) * q1.cos() + g12, g12];
        let fric = |w: S| c(viscous) * w + c(coulomb) * (w / c(0.05)).tanh();
        let tau = [u[0] - cor[0] - grav[0] - fric(w1), u[1] - cor[1] - grav[1] - fric(w2)];
        let det = m11 * m22 - m12 * m12;
        [w1, w2, (m22 * tau[0] - m12 * tau[1]) / det, (m11 * tau[1] - m12 * tau[0]) / det]
    }
}

fn check(x: &[f64], u: &[f64]) -> Result<([f64; 4], [f64; 2]), DynamicsError> {
    let x: [f64; 4] = x.try_into().map_err(|_| DynamicsError::Model(format!("x: expected 4, got {}", x.len())))?;
    let u: [f64; 2] = u.try_into().map_err(|_| DynamicsError::Model(format!("u: expected 2, got {}", u.len())))?;
    Ok((x, u))
}

impl Dynamics for Arm {
    fn state_dim(&self) -> usize {
        4
    }
    fn input_dim(&self) -> usize {
        2
    }
    fn eval(&mut self, x: &[f64], u: &[f64], xdot: &mut [f64]) -> Result<(), DynamicsError> {
        let (x, u) = check(x, u)?;
        xdot.copy_from_slice(&self.f(x, u));
        Ok(())
    }
    fn eval_with_jacobians(
        &mut self,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut [f64],
        dfdu: &mut [f64],
    ) -> Result<(), DynamicsError> {
        let (x, u) = check(x, u)?;
        // One pass per input direction: six evaluations of a 4-output function.
        for j in 0..6 {
            let xd = std::array::from_fn(|i| Dual(x[i], f64::from(u8::from(i == j))));
            let ud = std::array::from_fn(|i| Dual(u[i], f64::from(u8::from(i + 4 == j))));
            let out = self.f(xd, ud);
            for i in 0..4 {
                if j < 4 {
                    dfdx[i * 4 + j] = out[i].1;
                } else {
                    dfdu[i * 2 + j - 4] = out[i].1;
                }
                xdot[i] = out[i].0;
            }
        }
        Ok(())
    }
}

impl MechanicalSystem for Arm {
    fn velocity_rows(&self) -> &[usize] {
        &[2, 3]
    }
}

fn sample_tasks(count: usize, seed: u64) -> Vec<ArmTask> {
    let mut rng = Rng::new(seed);
    (0..count)
        .map(|_| ArmTask {
            payload: rng.uniform_in(0.0, 1.0),
            viscous: rng.uniform_in(0.0, 0.6),
            coulomb: rng.uniform_in(0.0, 0.4),
        })
        .collect()
}

/// A new target every 1.5 s.
fn targets(seed: u64, seconds: f64) -> Vec<[f64; 2]> {
    let mut rng = Rng::new(1000 + seed);
    (0..(seconds / 1.5).ceil() as usize).map(|_| [rng.uniform_in(-1.2, 1.2), rng.uniform_in(-1.5, 1.5)]).collect()
}

fn target_at(goals: &[[f64; 2]], k: usize) -> [f64; 2] {
    goals[((k as f64 * DT / 1.5) as usize).min(goals.len() - 1)]
}

fn ocp() -> Ocp {
    Ocp::builder(4, 2)
        .state_weight_diag(&[100.0, 100.0, 1.0, 1.0])
        .input_weight_diag(&[0.01, 0.01])
        .horizon(20)
        .dt(0.05)
        .input_bounds(&[-TORQUE; 2], &[TORQUE; 2])
        .build()
        .expect("a valid problem")
}

/// The true arm over one control period: 5 RK4 substeps (250 Hz), torques saturated.
struct Plant {
    arm: Arm,
    rk4: Rk4,
    x: [f64; 4],
}

impl Plant {
    fn new(task: ArmTask) -> Self {
        Self { arm: Arm { task }, rk4: Rk4::new(4, 2, 5, 1).expect("valid"), x: START }
    }
    fn step(&mut self, u: &[f64]) -> Result<(), Box<dyn std::error::Error>> {
        let u = [u[0].clamp(-TORQUE, TORQUE), u[1].clamp(-TORQUE, TORQUE)];
        let mut next = [0.0; 4];
        self.rk4.step(&mut self.arm, &self.x, &u, DT, &mut next)?;
        self.x = next;
        Ok(())
    }
}

fn collect(task: ArmTask, steps: usize, seed: u64) -> Result<TaskSamples, Box<dyn std::error::Error>> {
    let mut nominal = Arm { task: ArmTask::default() };
    let mut solver = RtiSolver::new(ocp(), nominal.clone(), RtiSettings::default())?;
    solver.initialize(&START, &[0.0; 2])?;
    let mut plant = Plant::new(task);
    let mut rng = Rng::new(seed);
    let goals = targets(seed, steps as f64 * DT);
    let (mut inputs, mut targets_out) = (Vec::new(), Vec::new());
    let (mut u, mut a) = ([0.0; 2], [0.0; 4]);
    for k in 0..steps {
        let x = plant.x;
        let goal = target_at(&goals, k);
        solver.set_constant_reference(&[goal[0], goal[1], 0.0, 0.0], &[0.0; 2])?;
        solver.step(&x, &mut u)?;
        for ui in &mut u {
            *ui = (*ui + 0.5 * rng.normal()).clamp(-TORQUE, TORQUE);
        }
        plant.step(&u)?;
        nominal.eval(&x, &u, &mut a)?;
        inputs.extend_from_slice(&[x[0], x[1], x[2], x[3], u[0], u[1]]);
        for r in [2, 3] {
            targets_out.push((plant.x[r] - x[r]) / DT - a[r]);
        }
    }
    Ok(TaskSamples { description: format!("{task:?}"), inputs, targets: targets_out })
}

/// One episode; returns the hold error (rad) and the fallback count.
fn episode(
    variant: Variant,
    mlp: &Mlp,
    task: ArmTask,
    seed: u64,
    seconds: f64,
    mut recorder: Option<&mut Recorder>,
) -> Result<(f64, usize), Box<dyn std::error::Error>> {
    let nominal = Arm { task: ArmTask::default() };
    let adapter = AdapterConfig { optimizer: AdamConfig::with_lr(1e-2), ..AdapterConfig::default() };
    let settings = ControllerSettings { adapter, control_period: DT, ..ControllerSettings::default() };
    let mut c = AdaptiveController::new(variant, ocp(), nominal, mlp.clone(), settings)?;
    c.start_episode(&START, &[0.0; 2])?;
    let mut plant = Plant::new(task);
    let goals = targets(10_000 + seed, seconds);
    let steps = (seconds / DT) as usize;
    let (mut u, mut squared, mut held, mut fallbacks) = ([0.0; 2], 0.0, 0usize, 0);
    let (window, hold) = ((1.5 / DT) as usize, (0.5 / DT) as usize);
    for k in 0..steps {
        let (x, goal) = (plant.x, target_at(&goals, k));
        let reference = [goal[0], goal[1], 0.0, 0.0];
        c.solver_mut().set_constant_reference(&reference, &[0.0; 2])?;
        let report = c.step(&x, &mut u)?;
        fallbacks += usize::from(matches!(report.mpc.status, SolverStatus::Fallback(_)));
        if let Some(r) = recorder.as_deref_mut() {
            let t = k as f64 * DT;
            r.state(t, &x)?;
            r.control(t, &u, u.iter().any(|v| v.abs() >= TORQUE))?;
            r.reference(t, &reference, 4)?;
            r.prediction(t, c.solver().predicted_states(), 4, c.solver().predicted_inputs(), 2)?;
        }
        plant.step(&u)?;
        if k % window >= window - hold {
            squared += (x[0] - goal[0]).powi(2) + (x[1] - goal[1]).powi(2);
            held += 2;
        }
    }
    Ok(((squared / held.max(1) as f64).sqrt(), fallbacks))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let cache = args.out.join("cache");
    std::fs::create_dir_all(&cache)?;

    // The dual-number Jacobians against central differences of `f`.
    let mut arm = Arm { task: ArmTask { payload: 0.7, viscous: 0.3, coulomb: 0.2 } };
    let (x, u) = ([0.3, -0.5, 0.8, -0.2], [2.0, -1.0]);
    let (mut f, mut a, mut b) = ([0.0; 4], [0.0; 16], [0.0; 8]);
    arm.eval_with_jacobians(&x, &u, &mut f, &mut a, &mut b)?;
    let mut worst = 0.0f64;
    for j in 0..4 {
        let (mut xp, mut xm, mut fp, mut fm) = (x, x, [0.0; 4], [0.0; 4]);
        xp[j] += 1e-6;
        xm[j] -= 1e-6;
        arm.eval(&xp, &u, &mut fp)?;
        arm.eval(&xm, &u, &mut fm)?;
        for i in 0..4 {
            worst = worst.max(((fp[i] - fm[i]) / 2e-6 - a[i * 4 + j]).abs());
        }
    }
    println!("nominal model: dual-number df/dx vs central differences, max difference {worst:.1e}");

    let started = std::time::Instant::now();
    let train = sample_tasks(args.tasks, 0);
    let tasks =
        train.iter().enumerate().map(|(i, &t)| collect(t, args.steps, i as u64)).collect::<Result<Vec<_>, _>>()?;
    let dataset = Dataset { system: "your_robot_arm".into(), input_dim: 6, target_dim: 2, tasks, config: "{}".into() };
    println!("data: {} tasks x {} steps in {:.1} s", args.tasks, args.steps, started.elapsed().as_secs_f64());

    let config = MetaTrainingConfig {
        layer_sizes: vec![6, 64, 64, 2],
        iterations: args.iterations,
        k: 20,
        inner_lr: 1e-3,
        outer_lr: 1e-3,
        tasks_per_batch: 0,
        ..PaperConfigDefaults::meta()
    };
    let outcome = meta_train("arm_rs", &dataset, &config, &cache, &Bars::new())?;
    println!(
        "meta-training: final meta-loss {:.4} ({}cached)",
        outcome.final_meta_loss,
        if outcome.cached { "" } else { "not " }
    );

    let fresh = Mlp::new(&[6, 64, 64, 2], Activation::Relu, 0)?;
    let test = sample_tasks(args.test_tasks, 1);
    println!("\nhold error (rad) over {} unseen tasks", test.len());
    println!("{:<10} {:>9} {:>9} {:>10}", "controller", "mean", "median", "fallbacks");
    for (name, variant, mlp) in [
        ("nominal", Variant::Nominal, &fresh),
        ("MLP", Variant::Mlp, &fresh),
        ("MetaMLP", Variant::MetaMlp, &outcome.mlp),
    ] {
        let mut rms = Vec::new();
        let mut fallbacks = 0;
        for (i, &task) in test.iter().enumerate() {
            let (r, f) = episode(variant, mlp, task, i as u64, args.seconds, None)?;
            rms.push(r);
            fallbacks += f;
        }
        let mean = rms.iter().sum::<f64>() / rms.len() as f64;
        rms.sort_by(f64::total_cmp);
        println!("{name:<10} {mean:9.3} {:9.3} {fallbacks:10}", rms[rms.len() / 2]);
    }

    let path = args.out.join("your_robot_metamlp.mcap");
    let metadata = BTreeMap::from([("system".to_string(), "two-link arm".to_string())]);
    let mut recorder = Recorder::create(&path, &metadata)?;
    episode(Variant::MetaMlp, &outcome.mlp, test[0], 0, args.seconds, Some(&mut recorder))?;
    recorder.finish()?;
    println!("\nrecorded one MetaMLP episode to {}", path.display());
    Ok(())
}

/// The paper's cart-pole MAML settings for the fields the arm does not change.
struct PaperConfigDefaults;

impl PaperConfigDefaults {
    fn meta() -> MetaTrainingConfig {
        metampc::experiments::paper::PaperConfig::default().cartpole_meta
    }
}
