//! Meta-learns the initial weights of a residual network on a family of residual functions and
//! shows what they buy: few-shot adaptation to an unseen member of the family, from the meta
//! init and from a fresh init, with the same samples and the same gradient steps.
//!
//! The family is the Van der Pol damping mismatch of the paper: with the nominal model at
//! `mu_nom = 0.7`, a system with damping `mu` has the acceleration residual
//! `r(x) = (mu - mu_nom) (1 - x1^2) x2`. Tasks are `mu in {0.0, 0.1, ..., 1.0}`; adaptation is
//! tested on held-out values of `mu`.
//!
//! `cargo run --release --example meta_residual -- --iterations 3000 --shots 50`

use std::time::Instant;

use clap::Parser;
use metampc::prelude::*;

#[derive(Parser, Debug)]
#[command(about = "Meta-train an MLP on a residual family and compare few-shot adaptation")]
struct Args {
    /// Meta-training iterations.
    #[arg(long, default_value_t = 3000)]
    iterations: usize,
    /// Samples per support and per query set during meta-training (K).
    #[arg(long, default_value_t = 50)]
    k: usize,
    /// Samples available when adapting to a new system (as in meta-training by default).
    #[arg(long, default_value_t = 50)]
    shots: usize,
    /// Seed of everything.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

const MU_NOMINAL: f64 = 0.7;

fn residual(mu: f64, x: &[f64]) -> f64 {
    (mu - MU_NOMINAL) * (1.0 - x[0] * x[0]) * x[1]
}

fn samples(mu: f64, n: usize, rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
    let x: Vec<f64> = (0..2 * n).map(|_| rng.uniform_in(-2.0, 2.0)).collect();
    let y = x.chunks(2).map(|p| residual(mu, p)).collect();
    (x, y)
}

/// Mean squared error on held-out points after `steps` inner-loop SGD steps on `shots` samples.
fn adapted_error(init: &Mlp, mu: f64, shots: usize, steps: usize, lr: f64, seed: u64) -> f64 {
    let mut rng = Rng::from_stream(seed, &[(mu * 1000.0) as u64]);
    let (sx, sy) = samples(mu, shots, &mut rng);
    let (tx, ty) = samples(mu, 500, &mut rng);
    let mut net = init.clone();
    let mut sgd = Sgd::new(SgdConfig { lr, ..SgdConfig::default() }).expect("a positive learning rate");
    let mut tuner = FineTuner::new(net.architecture(), shots.max(500), Loss::Mse);
    tuner.fit(&mut net, &mut sgd, Samples::new(&sx, &sy), steps).expect("finite data");
    let mut ws = net.workspace(500);
    net.loss(&mut ws, &tx, &ty, Loss::Mse).expect("finite data")
}

fn main() -> Result<(), NnError> {
    let args = Args::parse();
    let started = Instant::now();
    let sizes = [2, 64, 64, 1];
    let fresh = Mlp::new(&sizes, Activation::Relu, args.seed)?;
    let mut meta = fresh.clone();

    let mut rng = Rng::new(args.seed);
    let pools: Vec<(Vec<f64>, Vec<f64>)> = (0..=10).map(|i| samples(i as f64 / 10.0, 500, &mut rng)).collect();
    let tasks: Vec<Samples<'_>> = pools.iter().map(|(x, y)| Samples::new(x, y)).collect();
    let inner_lr = 1e-2;
    let config = MamlConfig {
        inner_lr,
        support_size: args.k,
        query_size: args.k,
        outer: AdamConfig::with_lr(1e-3),
        seed: args.seed,
        ..MamlConfig::default()
    };
    let mut maml = Maml::new(meta.architecture(), config)?;
    println!("meta-training {} on 11 tasks (mu = 0.0 .. 1.0), K = {}", meta.architecture().describe(), args.k);
    let mut window = 0.0;
    for it in 1..=args.iterations {
        window += maml.meta_step(&mut meta, &tasks)?.query_loss;
        if it % (args.iterations / 5).max(1) == 0 {
            println!(
                "  iteration {it:>6}: mean post-adaptation query loss {:.3e}",
                window / (args.iterations / 5).max(1) as f64
            );
            window = 0.0;
        }
    }
    println!("meta-training took {:.2} s\n", started.elapsed().as_secs_f64());

    println!("few-shot adaptation on unseen systems ({} samples, SGD lr {inner_lr}), held-out MSE:", args.shots);
    println!("{:>6} {:>6} {:>14} {:>14} {:>8}", "mu", "steps", "fresh init", "meta init", "ratio");
    let mut wins = 0;
    let mut total = 0;
    for &mu in &[0.05, 0.2, 0.45, 0.85] {
        for &steps in &[1usize, 5, 20] {
            let e_fresh = adapted_error(&fresh, mu, args.shots, steps, inner_lr, args.seed);
            let e_meta = adapted_error(&meta, mu, args.shots, steps, inner_lr, args.seed);
            wins += usize::from(e_meta < e_fresh);
            total += 1;
            println!("{mu:>6.2} {steps:>6} {e_fresh:>14.4e} {e_meta:>14.4e} {:>7.1}x", e_fresh / e_meta);
        }
    }
    println!(
        "\nthe meta init adapts better in {wins} of {total} cases; total time {:.2} s",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
