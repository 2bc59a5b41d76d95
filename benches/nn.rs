//! Neural-core benchmarks on the quadrotor residual network [8, 64, 64, 64, 3], float64, one
//! thread. Ids: `nn/forward_1`, `nn/jacobian_1`, `nn/finetune_update`, `nn/maml_step`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use metampc::prelude::*;

const SIZES: [usize; 5] = [8, 64, 64, 64, 3];

fn random_rows(rng: &mut Rng, rows: usize, cols: usize) -> Vec<f64> {
    (0..rows * cols).map(|_| rng.normal()).collect()
}

fn bench_nn(c: &mut Criterion) {
    let mlp = Mlp::new(&SIZES, Activation::Relu, 0).unwrap();
    let mut rng = Rng::new(1);
    let mut group = c.benchmark_group("nn");

    let x = random_rows(&mut rng, 1, 8);
    let mut ws = mlp.workspace(1);
    let mut y = vec![0.0; 3];
    group.bench_function("forward_1", |b| b.iter(|| mlp.forward(&mut ws, black_box(&x), &mut y).unwrap()));

    let mut jac = vec![0.0; 3 * 8];
    group.bench_function("jacobian_1", |b| {
        b.iter(|| mlp.input_jacobian(&mut ws, black_box(&x), Some(&mut y), &mut jac).unwrap())
    });

    // 20 full-batch Adam steps on K = 20 samples (MSE): one online adaptation update.
    let inputs = random_rows(&mut rng, 20, 8);
    let targets = random_rows(&mut rng, 20, 3);
    let mut tuner = FineTuner::new(mlp.architecture(), 20, Loss::Mse);
    let mut net = mlp.clone();
    let mut adam = Adam::new(AdamConfig::default()).unwrap();
    group.bench_function("finetune_update", |b| {
        b.iter(|| {
            net.set_params(mlp.params()).unwrap();
            adam.reset();
            tuner.fit(&mut net, &mut adam, Samples::new(&inputs, &targets), 20).unwrap()
        })
    });

    // One second-order MAML step: 10 tasks, K = 20 support + 20 query, one inner step.
    let sets_data: Vec<[Vec<f64>; 4]> = (0..10)
        .map(|_| {
            [
                random_rows(&mut rng, 20, 8),
                random_rows(&mut rng, 20, 3),
                random_rows(&mut rng, 20, 8),
                random_rows(&mut rng, 20, 3),
            ]
        })
        .collect();
    let sets: Vec<SupportQuery<'_>> = sets_data
        .iter()
        .map(|[sx, sy, qx, qy]| SupportQuery { support: Samples::new(sx, sy), query: Samples::new(qx, qy) })
        .collect();
    let config = MamlConfig { threads: 1, tasks_per_batch: 10, ..MamlConfig::default() };
    let mut maml = Maml::new(mlp.architecture(), config).unwrap();
    let mut meta = mlp.clone();
    group.bench_function("maml_step", |b| b.iter(|| maml.meta_step_with_sets(&mut meta, black_box(&sets)).unwrap()));
    group.finish();
}

criterion_group!(benches, bench_nn);
criterion_main!(benches);
