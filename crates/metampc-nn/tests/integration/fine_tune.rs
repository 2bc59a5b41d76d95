//! Fine-tuning that keeps its best iterate: the kept weights are those of the lowest batch loss
//! along the same Adam trajectory as a plain fit (checked against a hand-written loop), so an
//! update never ends above its start.

use metampc_nn::{Activation, Adam, AdamConfig, Architecture, FineTuner, Loss, Mlp, Optimizer, Samples, Workspace};

fn batch(arch: &Architecture, n: usize) -> (Vec<f64>, Vec<f64>) {
    let x: Vec<f64> = (0..n * arch.input_dim()).map(|i| ((i * 37 % 11) as f64 - 5.0) / 5.0).collect();
    let y: Vec<f64> = (0..n * arch.output_dim()).map(|i| ((i * 13 % 7) as f64 - 3.0) / 10.0).collect();
    (x, y)
}

/// The batch losses at the start and after every step of Adam (lr `lr`), written out.
fn trajectory(arch: &Architecture, start: &[f64], x: &[f64], y: &[f64], lr: f64, steps: usize) -> Vec<(f64, Vec<f64>)> {
    let mut params = start.to_vec();
    let mut adam = Adam::new(AdamConfig::with_lr(lr)).unwrap();
    let mut ws = Workspace::new(arch, x.len() / arch.input_dim());
    let mut grads = vec![0.0; params.len()];
    let mut out = Vec::new();
    for _ in 0..=steps {
        let loss = arch.loss_and_gradient(&params, &mut ws, x, y, Loss::Mse, &mut grads).unwrap();
        out.push((loss, params.clone()));
        adam.step(&mut params, &grads).unwrap();
    }
    out
}

#[test]
fn the_kept_iterate_is_the_lowest_loss_of_the_adam_trajectory() {
    let mlp = Mlp::new(&[4, 16, 16, 2], Activation::Relu, 7).unwrap();
    let arch = mlp.architecture().clone();
    let (x, y) = batch(&arch, 20);
    // A learning rate too large for this batch, so the trajectory goes up and down.
    for (lr, steps) in [(1e-3, 20), (0.3, 20), (0.05, 1), (0.05, 0)] {
        let expected = trajectory(&arch, mlp.params(), &x, &y, lr, steps);
        let (best_loss, best_params) =
            expected.iter().min_by(|a, b| a.0.total_cmp(&b.0)).map(|(l, p)| (*l, p.clone())).unwrap();
        let mut tuner = FineTuner::new(&arch, 20, Loss::Mse);
        let mut params = mlp.params().to_vec();
        let mut best = vec![0.0; params.len()];
        let mut adam = Adam::new(AdamConfig::with_lr(lr)).unwrap();
        let r = tuner
            .fit_params_keeping_best(&arch, &mut params, &mut adam, Samples::new(&x, &y), steps, &mut best)
            .unwrap();
        assert_eq!(r.loss_before, expected[0].0, "lr {lr}");
        assert!(
            (r.loss_after - best_loss).abs() <= 1e-15 * best_loss.max(1.0),
            "lr {lr}: {} vs {best_loss}",
            r.loss_after
        );
        assert!(r.loss_after <= r.loss_before);
        let gap = params.iter().zip(&best_params).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(gap <= 1e-12, "lr {lr}: kept weights differ by {gap}");
    }
}

#[test]
fn a_wrong_buffer_is_an_error() {
    let mlp = Mlp::new(&[4, 8, 2], Activation::Relu, 1).unwrap();
    let arch = mlp.architecture().clone();
    let (x, y) = batch(&arch, 5);
    let mut params = mlp.params().to_vec();
    let mut best = vec![0.0; 3];
    let mut adam = Adam::new(AdamConfig::default()).unwrap();
    let mut tuner = FineTuner::new(&arch, 5, Loss::Mse);
    assert!(tuner.fit_params_keeping_best(&arch, &mut params, &mut adam, Samples::new(&x, &y), 3, &mut best).is_err());
}
