//! An `Mlp` reuses the packed `W^T` a workspace holds for its current parameters, and never a
//! stale one: every way the parameters can change (`params_mut`, `set_params`, another network
//! or raw parameters through the same workspace, a clone that is then changed) gives, bit for
//! bit, what a fresh workspace gives.

use metampc_core::Rng;
use metampc_nn::{Activation, Mlp, Workspace};

const SIZES: [usize; 4] = [4, 16, 16, 2];
const BATCH: usize = 7;

fn inputs(seed: u64) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    (0..BATCH * SIZES[0]).map(|_| rng.normal()).collect()
}

/// Outputs and input Jacobians of `mlp` through `ws`.
fn evaluate(mlp: &Mlp, ws: &mut Workspace, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (n_in, n_out) = (SIZES[0], SIZES[SIZES.len() - 1]);
    let mut y = vec![0.0; BATCH * n_out];
    mlp.forward(ws, x, &mut y).unwrap();
    let mut y2 = vec![0.0; BATCH * n_out];
    let mut jac = vec![0.0; BATCH * n_out * n_in];
    mlp.input_jacobians(ws, x, Some(&mut y2), &mut jac).unwrap();
    assert_eq!(bits(&y), bits(&y2));
    (y, jac)
}

/// What a workspace that has never seen a network gives.
fn fresh(mlp: &Mlp, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
    evaluate(mlp, &mut mlp.workspace(BATCH), x)
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn assert_same(actual: (Vec<f64>, Vec<f64>), expected: (Vec<f64>, Vec<f64>), what: &str) {
    assert_eq!(bits(&actual.0), bits(&expected.0), "{what}: outputs");
    assert_eq!(bits(&actual.1), bits(&expected.1), "{what}: Jacobians");
}

#[test]
fn repeated_passes_reuse_nothing_stale() {
    let x = inputs(1);
    let mut mlp = Mlp::new(&SIZES, Activation::Tanh, 3).unwrap();
    let mut ws = mlp.workspace(BATCH);
    let first = evaluate(&mlp, &mut ws, &x);
    assert_same(evaluate(&mlp, &mut ws, &x), fresh(&mlp, &x), "same parameters again");

    mlp.params_mut()[5] += 0.25;
    let changed = evaluate(&mlp, &mut ws, &x);
    assert_ne!(bits(&changed.0), bits(&first.0), "the change must show");
    assert_same(changed, fresh(&mlp, &x), "after params_mut");

    let mut other = mlp.params().to_vec();
    other[0] -= 0.5;
    mlp.set_params(&other).unwrap();
    assert_same(evaluate(&mlp, &mut ws, &x), fresh(&mlp, &x), "after set_params");
}

#[test]
fn networks_and_raw_parameters_sharing_a_workspace() {
    let x = inputs(2);
    let a = Mlp::new(&SIZES, Activation::Relu, 4).unwrap();
    let b = Mlp::new(&SIZES, Activation::Relu, 5).unwrap();
    let mut ws = a.workspace(BATCH);
    for _ in 0..2 {
        assert_same(evaluate(&a, &mut ws, &x), fresh(&a, &x), "a after b");
        assert_same(evaluate(&b, &mut ws, &x), fresh(&b, &x), "b after a");
    }
    // Raw parameters through the architecture pack their own W^T into the same workspace.
    let mut y = vec![0.0; BATCH * 2];
    a.architecture().forward(b.params(), &mut ws, &x, &mut y).unwrap();
    assert_same(evaluate(&a, &mut ws, &x), fresh(&a, &x), "a after raw parameters");
    // A batch of one does not pack, and must not disturb what is packed.
    let mut y1 = vec![0.0; 2];
    b.forward(&mut ws, &x[..SIZES[0]], &mut y1).unwrap();
    assert_same(evaluate(&a, &mut ws, &x), fresh(&a, &x), "a after b on one sample");
}

#[test]
fn a_clone_shares_the_packing_until_either_changes() {
    let x = inputs(3);
    let original = Mlp::new(&SIZES, Activation::Silu, 6).unwrap();
    let mut copy = original.clone();
    let mut ws = original.workspace(BATCH);
    evaluate(&original, &mut ws, &x);
    assert_same(evaluate(&copy, &mut ws, &x), fresh(&original, &x), "an unchanged clone");
    copy.params_mut()[1] *= -1.0;
    assert_same(evaluate(&copy, &mut ws, &x), fresh(&copy, &x), "the changed clone");
    assert_same(evaluate(&original, &mut ws, &x), fresh(&original, &x), "the original after its clone");
    assert_eq!(original, original.clone(), "equality ignores the generation");
    assert_ne!(original, copy);
}
