//! Replays the cart-pole trials of the paper's configuration and writes every QP that the
//! structured path could not solve (or that fell back) to a snapshot file: the source of the
//! regression fixtures in `crates/metampc-mpc/tests/integration/fixtures/`.
//!
//! `cargo run --release --example dump_failing_qps -- --variant nominal --scaled --out qps.txt`

use clap::Parser;
use metampc::adapt::Variant;
use metampc::experiments::closed_loop::{ControllerSpec, build_controller};
use metampc::experiments::paper::PaperConfig;
use metampc::experiments::systems::{CartPoleRobot, Robot};
use metampc::mpc::{QpSnapshot, SolverStatus};
use metampc::sim::tasks::Trial;

#[derive(Parser, Debug)]
struct Args {
    /// `nominal` or `mlp`.
    #[arg(long, default_value = "nominal")]
    variant: String,
    /// Stage costs x dt (acados' cost scaling).
    #[arg(long)]
    scaled: bool,
    /// A learned model's failed step is not retried on the nominal model (so that the failing
    /// QP is the learned one).
    #[arg(long)]
    no_nominal_fallback: bool,
    #[arg(long, default_value_t = 100)]
    trials: u64,
    /// At most this many snapshots are written.
    #[arg(long, default_value_t = 1000)]
    keep: usize,
    #[arg(long)]
    out: Option<std::path::PathBuf>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let config = PaperConfig::default();
    let exp = &config.cartpole;
    let robot = CartPoleRobot;
    let variant = match args.variant.as_str() {
        "mlp" => Variant::Mlp,
        _ => Variant::Nominal,
    };
    let (mut snapshots, mut structured, mut fallbacks) = (Vec::new(), 0usize, 0usize);
    let mut reasons = std::collections::BTreeMap::<String, usize>::new();
    for seed in exp.first_seed..exp.first_seed + args.trials {
        let trial = Trial::new(seed);
        let x0 = exp.protocol.initial_state(&robot, (seed - exp.first_seed) as usize, &trial)?;
        let params = robot.with_gravity(robot.true_params(), exp.gravity);
        let mut plant = robot.trial_plant(&params, &trial, &exp.noise_std, exp.physics_substeps)?;
        let spec = ControllerSpec {
            variant,
            meta_init: None,
            network_seed: trial.network_seed(),
            adapter: exp.adaptation,
            rti: exp.mpc,
            scale_stage_costs: args.scaled,
            gravity: exp.gravity,
        };
        let dt = plant.settings().control_period();
        let mut controller = build_controller(&robot, &spec, dt)?;
        controller.set_nominal_fallback(!args.no_nominal_fallback);
        let n = 4;
        plant.reset(&x0)?;
        let mut y = vec![0.0; n];
        plant.measure(&mut y)?;
        let u_ref = robot.input_reference_with_gravity(exp.gravity);
        controller.start_episode(&y, &u_ref)?;
        let horizon = controller.solver().ocp().horizon();
        let mut stage = vec![0.0; n];
        robot.reference(0.0, &mut stage);
        let x_ref: Vec<f64> = (0..=horizon).flat_map(|_| stage.iter().copied()).collect();
        controller.solver_mut().set_state_reference(&x_ref)?;
        let u_refs: Vec<f64> = (0..horizon).flat_map(|_| u_ref.iter().copied()).collect();
        controller.solver_mut().set_input_reference(&u_refs)?;
        let mut u = vec![0.0; 1];
        let steps = (exp.duration / dt).round() as usize;
        for k in 0..steps {
            let report = controller.step(&y, &mut u)?;
            let mpc = report.mpc;
            let failed = !mpc.status.is_solved();
            if let Some(why) = mpc.structured_failure {
                structured += 1;
                *reasons.entry(format!("structured:{why:?}")).or_default() += 1;
            }
            if let SolverStatus::Fallback(why) = mpc.status {
                *reasons.entry(format!("fallback:{why:?}")).or_default() += 1;
            }
            if let SolverStatus::Acceptable(why) = mpc.status {
                *reasons.entry(format!("acceptable:{why:?}")).or_default() += 1;
            }
            if let Some(why) = report.learned_failure {
                *reasons.entry(format!("learned:{why:?}")).or_default() += 1;
            }
            fallbacks += usize::from(failed);
            if (failed || mpc.structured_failure.is_some()) && snapshots.len() < args.keep {
                if let Some(s) = controller.solver().qp_snapshot() {
                    eprintln!("seed {seed} step {k}: {:?} {:?}", mpc.status, mpc.structured_failure);
                    snapshots.push(s);
                }
            }
            let outcome = plant.step(&u)?;
            if !outcome.status.is_running() {
                break;
            }
            plant.measure(&mut y)?;
        }
    }
    println!("{} trials: {structured} structured hand-offs, {fallbacks} fallback steps; {reasons:?}", args.trials);
    if let Some(path) = args.out {
        std::fs::write(&path, QpSnapshot::to_text(&snapshots)?)?;
        println!("wrote {} snapshots to {}", snapshots.len(), path.display());
    }
    Ok(())
}
