//! How the cost grows with the problem, what a user sizing a controller asks first. Criterion
//! group `scaling`, one thread, each step a `prepare()` + `feedback()` along a recorded
//! closed-loop trajectory of the quadrotor (as `benches/mpc.rs` does):
//! - `scaling/nominal_step/N` and `scaling/mlp_step/N`: the nominal model and the
//!   `[8, 64, 64, 64, 3]` residual, horizon `N` in {10, 20, 40, 80, 160} (the Riccati path,
//!   `O(N)` per iteration);
//! - `scaling/mlp_step_width/wW_dD`: `N = 20`, the residual `[8, W x D, 3]` (`D` hidden layers
//!   of `W` units), `W` in {32, 64, 128, 256}, `D` in {2, 3, 4};
//! - `scaling/finetune_update/wW_dD`: one online update on those networks (20 full-batch Adam
//!   steps on K = 20 samples, MSE), as `nn/finetune_update`.
//!
//! `python python/benches/scaling.py` reads the medians criterion writes, fits the log-log
//! slope of each curve and draws the figure of the README.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkGroup, BenchmarkId, Criterion, criterion_group, criterion_main, measurement::WallTime};
use metampc::dynamics::{Dynamics, Quadrotor, QuadrotorParams, ResidualDynamics, Rk4};
use metampc::experiments::ocps;
use metampc::mpc::{Ocp, RtiSettings, RtiSolver};
use metampc::prelude::*;

const HORIZONS: [usize; 5] = [10, 20, 40, 80, 160];
const WIDTHS: [usize; 4] = [32, 64, 128, 256];
const DEPTHS: [usize; 3] = [2, 3, 4];
const X0: [f64; 6] = [0.8, 0.05, 0.6, -0.05, 0.15, 0.0];
const TARGET: [f64; 6] = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];

/// A random residual whose output layer is scaled down, so that the closed loop behaves like one
/// with a trained residual (the arithmetic is the same).
fn small_residual(sizes: &[usize], seed: u64) -> Mlp {
    let mut mlp = Mlp::new(sizes, Activation::Relu, seed).unwrap();
    let arch = mlp.architecture().clone();
    for p in &mut mlp.params_mut()[arch.weight_range(arch.num_layers() - 1).start..] {
        *p *= 0.01;
    }
    mlp
}

fn sizes(width: usize, depth: usize) -> Vec<usize> {
    let mut s = vec![8];
    s.extend(std::iter::repeat_n(width, depth));
    s.push(3);
    s
}

fn solver<D: Dynamics>(model: D, horizon: usize) -> RtiSolver<D> {
    let ocp: Ocp = ocps::paper_quadrotor_builder(&QuadrotorParams::default()).horizon(horizon).build().unwrap();
    let hover = QuadrotorParams::nominal().hover_thrust();
    let mut s = RtiSolver::new(ocp, model, RtiSettings::default()).unwrap();
    s.set_constant_reference(&TARGET, &[hover; 2]).unwrap();
    s.initialize(&X0, &[hover; 2]).unwrap();
    s
}

fn with_residual(mlp: &Mlp) -> ResidualDynamics<Quadrotor> {
    ResidualDynamics::on_velocity_rows(Quadrotor::new(QuadrotorParams::nominal()).unwrap(), mlp.clone()).unwrap()
}

/// The measured states of a closed loop under `solver` on the true quadrotor (20 ms periods).
fn record<D: Dynamics>(solver: &mut RtiSolver<D>, steps: usize) -> Vec<[f64; 6]> {
    let mut plant = Quadrotor::new(QuadrotorParams::default()).unwrap();
    let mut rk4 = Rk4::new(6, 2, 5, 1).unwrap();
    let (mut x, mut u, mut next) = (X0, [0.0; 2], [0.0; 6]);
    let mut states = Vec::with_capacity(steps);
    for _ in 0..steps {
        states.push(x);
        solver.step(&x, &mut u).unwrap();
        rk4.step(&mut plant, &x, &u, 0.02, &mut next).unwrap();
        x = next;
    }
    states
}

fn bench_steps<D: Dynamics>(
    group: &mut BenchmarkGroup<'_, WallTime>,
    id: BenchmarkId,
    make: impl Fn() -> RtiSolver<D>,
) {
    let states = record(&mut make(), 200);
    let mut s = make();
    let (mut u, mut i) = ([0.0; 2], 0);
    group.bench_function(id, |b| {
        b.iter(|| {
            let report = s.step(black_box(&states[i % states.len()]), &mut u).unwrap();
            i += 1;
            report
        })
    });
}

fn scaling(c: &mut Criterion) {
    let mut group = c.benchmark_group("scaling");
    group.sample_size(20).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    let paper = small_residual(&[8, 64, 64, 64, 3], 7);
    for n in HORIZONS {
        bench_steps(&mut group, BenchmarkId::new("nominal_step", n), || {
            solver(Quadrotor::new(QuadrotorParams::nominal()).unwrap(), n)
        });
        bench_steps(&mut group, BenchmarkId::new("mlp_step", n), || solver(with_residual(&paper), n));
    }
    let mut rng = Rng::new(1);
    let inputs: Vec<f64> = (0..20 * 8).map(|_| rng.normal()).collect();
    let targets: Vec<f64> = (0..20 * 3).map(|_| rng.normal()).collect();
    for depth in DEPTHS {
        for width in WIDTHS {
            let name = format!("w{width}_d{depth}");
            let mlp = small_residual(&sizes(width, depth), 7);
            bench_steps(&mut group, BenchmarkId::new("mlp_step_width", &name), || solver(with_residual(&mlp), 20));
            let mut tuner = FineTuner::new(mlp.architecture(), 20, Loss::Mse);
            let (mut net, mut adam) = (mlp.clone(), Adam::new(AdamConfig::default()).unwrap());
            group.bench_function(BenchmarkId::new("finetune_update", &name), |b| {
                b.iter(|| {
                    net.set_params(mlp.params()).unwrap();
                    adam.reset();
                    tuner.fit(&mut net, &mut adam, Samples::new(&inputs, &targets), 20).unwrap()
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, scaling);
criterion_main!(benches);
