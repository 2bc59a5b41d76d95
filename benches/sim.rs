//! Plant benchmarks: one 10 s episode at 50 Hz control and 250 Hz physics under a fixed input
//! sequence. Ids: `sim/cartpole_episode`, `sim/quadrotor_episode`.

use criterion::{Criterion, criterion_group, criterion_main};
use metampc::dynamics::QuadrotorParams;
use metampc::sim::{CartPoleConfig, Plant, PlantSettings, RapierCartPole, RapierQuadrotor};

fn episode(plant: &mut dyn Plant, x0: &[f64], inputs: &[Vec<f64>]) -> f64 {
    plant.reset(x0).unwrap();
    for u in inputs {
        plant.step(u).unwrap();
    }
    plant.state()[0]
}

fn benches(c: &mut Criterion) {
    let mut group = c.benchmark_group("sim");
    let cart_inputs: Vec<Vec<f64>> = (0..500).map(|k| vec![3.0 * (k as f64 * 0.02 * 7.0).sin()]).collect();
    let mut cart = RapierCartPole::new(CartPoleConfig::default(), PlantSettings::default()).unwrap();
    group.bench_function("cartpole_episode", |b| b.iter(|| episode(&mut cart, &[0.0, 0.0, 0.1, 0.0], &cart_inputs)));
    let p = QuadrotorParams::default();
    let h = p.hover_thrust();
    let quad_inputs: Vec<Vec<f64>> = (0..500)
        .map(|k| vec![h * (1.0 + 0.002 * (k as f64 * 0.1).sin()), h * (1.0 + 0.002 * (k as f64 * 0.13).cos())])
        .collect();
    let mut quad = RapierQuadrotor::new(p, PlantSettings::default()).unwrap();
    group.bench_function("quadrotor_episode", |b| {
        b.iter(|| episode(&mut quad, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], &quad_inputs))
    });
    group.finish();
}

criterion_group!(sim, benches);
criterion_main!(sim);
