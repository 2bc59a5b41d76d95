//! MAML: the exact meta-gradient against finite differences of the meta-objective, the
//! first-order variant, several inner steps, and bitwise determinism across thread counts.

use crate::common;

use common::*;
use metampc_core::Rng;
use metampc_nn::{Activation, Loss, Maml, MamlConfig, MamlOrder, Mlp, NnError, Samples, SupportQuery};
use proptest::prelude::*;

struct TaskData {
    sx: Vec<f64>,
    sy: Vec<f64>,
    qx: Vec<f64>,
    qy: Vec<f64>,
}

fn tasks(rng: &mut Rng, count: usize, k: usize, n_in: usize, n_out: usize) -> Vec<TaskData> {
    (0..count)
        .map(|_| TaskData {
            sx: random_vec(rng, k * n_in, 1.0),
            sy: random_vec(rng, k * n_out, 1.0),
            qx: random_vec(rng, k * n_in, 1.0),
            qy: random_vec(rng, k * n_out, 1.0),
        })
        .collect()
}

fn sets(data: &[TaskData]) -> Vec<SupportQuery<'_>> {
    data.iter()
        .map(|t| SupportQuery { support: Samples::new(&t.sx, &t.sy), query: Samples::new(&t.qx, &t.qy) })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// d/dr F(theta + r v) by central differences equals <grad F, v>, and coordinate-wise too.
    #[test]
    fn second_order_meta_gradient_matches_finite_differences(
        seed in any::<u64>(), act in 1usize..4, steps in 1usize..4, huber in any::<bool>(), hidden in 2usize..7,
    ) {
        let sizes = [3, hidden, hidden, 2];
        let mlp = Mlp::new(&sizes, ACTIVATIONS[act], seed).unwrap();
        let mut rng = Rng::new(seed ^ 1);
        let data = tasks(&mut rng, 3, 5, 3, 2);
        let sets = sets(&data);
        let loss = if huber { Loss::Huber { delta: 10.0 } } else { Loss::Mse };
        let config = MamlConfig { inner_lr: 0.1, inner_steps: steps, loss, threads: 1, ..MamlConfig::default() };
        let mut maml = Maml::new(mlp.architecture(), config).unwrap();
        let n = mlp.architecture().num_params();
        let mut grad = vec![0.0; n];
        let objective = maml.meta_gradient(mlp.params(), &sets, &mut grad).unwrap();
        prop_assert!(close(objective, maml.meta_objective(mlp.params(), &sets).unwrap(), 1e-12));
        let h = 1e-5;
        let at = |shift: &dyn Fn(usize) -> f64| {
            let p: Vec<f64> = mlp.params().iter().enumerate().map(|(i, v)| v + shift(i)).collect();
            maml.meta_objective(&p, &sets).unwrap()
        };
        let v = random_vec(&mut rng, n, 1.0);
        let fd = (at(&|i| h * v[i]) - at(&|i| -h * v[i])) / (2.0 * h);
        let analytic: f64 = grad.iter().zip(&v).map(|(g, vi)| g * vi).sum();
        prop_assert!(close(analytic, fd, 1e-6), "directional: {analytic} vs {fd}");
        for i in (0..n).step_by(5) {
            let fd = (at(&|j| if j == i { h } else { 0.0 }) - at(&|j| if j == i { -h } else { 0.0 })) / (2.0 * h);
            prop_assert!(close(grad[i], fd, 1e-6), "coordinate {i}: {} vs {fd}", grad[i]);
        }
    }
}

#[test]
fn first_order_is_the_query_gradient_at_the_adapted_weights() {
    let mlp = Mlp::new(&[4, 8, 8, 2], Activation::Tanh, 3).unwrap();
    let arch = mlp.architecture().clone();
    let mut rng = Rng::new(2);
    let data = tasks(&mut rng, 2, 6, 4, 2);
    let sets = sets(&data);
    let config = MamlConfig { inner_lr: 0.05, order: MamlOrder::First, threads: 1, ..MamlConfig::default() };
    let mut maml = Maml::new(&arch, config).unwrap();
    let mut grad = vec![0.0; arch.num_params()];
    maml.meta_gradient(mlp.params(), &sets, &mut grad).unwrap();
    let mut ws = mlp.workspace(6);
    let mut expected = vec![0.0; arch.num_params()];
    for t in &data {
        let mut g = vec![0.0; arch.num_params()];
        arch.loss_and_gradient(mlp.params(), &mut ws, &t.sx, &t.sy, Loss::Mse, &mut g).unwrap();
        let adapted: Vec<f64> = mlp.params().iter().zip(&g).map(|(p, g)| p - 0.05 * g).collect();
        arch.loss_and_gradient(&adapted, &mut ws, &t.qx, &t.qy, Loss::Mse, &mut g).unwrap();
        for (e, gi) in expected.iter_mut().zip(&g) {
            *e += gi / data.len() as f64;
        }
    }
    for (a, b) in grad.iter().zip(&expected) {
        assert!(close(*a, *b, 1e-13));
    }
    // And it differs from the exact second-order gradient.
    let mut exact = Maml::new(&arch, MamlConfig { order: MamlOrder::Second, ..config }).unwrap();
    let mut second = vec![0.0; arch.num_params()];
    exact.meta_gradient(mlp.params(), &sets, &mut second).unwrap();
    assert!(grad.iter().zip(&second).any(|(a, b)| (a - b).abs() > 1e-6));
}

fn run_sampled(threads: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut mlp = Mlp::new(&[8, 64, 64, 64, 3], Activation::Relu, 5).unwrap();
    let mut rng = Rng::new(77);
    let pools: Vec<(Vec<f64>, Vec<f64>)> =
        (0..7).map(|_| (random_vec(&mut rng, 60 * 8, 1.0), random_vec(&mut rng, 60 * 3, 1.0))).collect();
    let tasks: Vec<Samples<'_>> = pools.iter().map(|(x, y)| Samples::new(x, y)).collect();
    let config = MamlConfig { tasks_per_batch: 5, threads, seed, ..MamlConfig::default() };
    let mut maml = Maml::new(mlp.architecture(), config).unwrap();
    let mut losses = Vec::new();
    for _ in 0..4 {
        let report = maml.meta_step(&mut mlp, &tasks).unwrap();
        losses.push(report.query_loss);
    }
    (mlp.params().to_vec(), losses)
}

#[test]
fn sampled_meta_steps_are_bitwise_identical_for_any_thread_count() {
    let (p1, l1) = run_sampled(1, 42);
    let (p2, l2) = run_sampled(2, 42);
    let (p4, l4) = run_sampled(4, 42);
    let (p0, l0) = run_sampled(0, 42);
    for other in [&p2, &p4, &p0] {
        assert!(p1.iter().zip(other.iter()).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
    for other in [&l2, &l4, &l0] {
        assert!(l1.iter().zip(other.iter()).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
    let (p_other_seed, _) = run_sampled(1, 43);
    assert_ne!(p1, p_other_seed, "the seed must change the sampling");
}

#[test]
fn meta_training_reduces_the_post_adaptation_loss_on_a_task_family() {
    // Tasks y = a sin(x + phase): the classic MAML sine family, small.
    let mut rng = Rng::new(8);
    let pools: Vec<(Vec<f64>, Vec<f64>)> = (0..20)
        .map(|_| {
            let (amp, phase) = (rng.uniform_in(0.5, 2.0), rng.uniform_in(0.0, 3.0));
            let x: Vec<f64> = (0..40).map(|_| rng.uniform_in(-3.0, 3.0)).collect();
            let y = x.iter().map(|v| amp * (v + phase).sin()).collect();
            (x, y)
        })
        .collect();
    let tasks: Vec<Samples<'_>> = pools.iter().map(|(x, y)| Samples::new(x, y)).collect();
    let mut mlp = Mlp::new(&[1, 32, 32, 1], Activation::Tanh, 1).unwrap();
    let config = MamlConfig {
        inner_lr: 0.05,
        support_size: 10,
        query_size: 10,
        tasks_per_batch: 10,
        outer: metampc_nn::AdamConfig::with_lr(3e-3),
        ..MamlConfig::default()
    };
    let mut maml = Maml::new(mlp.architecture(), config).unwrap();
    let first: f64 = (0..10).map(|_| maml.meta_step(&mut mlp, &tasks).unwrap().query_loss).sum::<f64>() / 10.0;
    for _ in 0..400 {
        maml.meta_step(&mut mlp, &tasks).unwrap();
    }
    let last: f64 = (0..10).map(|_| maml.meta_step(&mut mlp, &tasks).unwrap().query_loss).sum::<f64>() / 10.0;
    assert!(last < 0.5 * first, "meta-loss {first} -> {last}");
}

#[test]
fn bad_maml_input_is_a_typed_error() {
    let mut mlp = Mlp::new(&[2, 4, 1], Activation::Relu, 0).unwrap();
    let mut maml =
        Maml::new(mlp.architecture(), MamlConfig { support_size: 5, query_size: 5, ..MamlConfig::default() }).unwrap();
    let (x, y) = (vec![0.1; 2 * 8], vec![0.2; 8]);
    let small = [Samples::new(&x, &y)];
    assert!(matches!(
        maml.meta_step(&mut mlp, &small),
        Err(NnError::NotEnoughSamples { task: 0, needed: 10, available: 8 })
    ));
    assert!(matches!(maml.meta_step(&mut mlp, &[]), Err(NnError::EmptyBatch { .. })));
    let ragged = [Samples::new(&x[..5], &y[..2])];
    assert!(matches!(maml.meta_step(&mut mlp, &ragged), Err(NnError::RaggedBatch { .. })));
    let mut bad_x = vec![0.1; 2 * 12];
    bad_x[3] = f64::NAN;
    let y12 = vec![0.0; 12];
    let mut saw_error = false;
    // The NaN sample is caught whenever a split draws it, and such a step leaves the weights as
    // they were.
    for _ in 0..20 {
        let before = mlp.params().to_vec();
        if let Err(e) = maml.meta_step(&mut mlp, &[Samples::new(&bad_x, &y12)]) {
            assert!(matches!(e, NnError::NonFinite(_)), "{e}");
            assert_eq!(mlp.params(), &before[..]);
            saw_error = true;
            break;
        }
    }
    assert!(saw_error);
    let mut other_mut = Mlp::new(&[3, 4, 1], Activation::Relu, 0).unwrap();
    assert!(matches!(maml.meta_step(&mut other_mut, &small), Err(NnError::ArchitectureMismatch { .. })));
}
