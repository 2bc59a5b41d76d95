//! Bad input never panics and never produces NaN weights: each case is a typed error.

use metampc_core::NonFinite;
use metampc_nn::{
    Activation, Adam, AdamConfig, Architecture, FineTuner, Loss, Mlp, NnError, Optimizer, Samples, Sgd, SgdConfig,
};

#[test]
fn architectures_need_two_positive_sizes() {
    assert!(matches!(Architecture::new(&[3], Activation::Relu), Err(NnError::InvalidSetting(s)) if s.name == "sizes"));
    assert!(matches!(Architecture::new(&[], Activation::Relu), Err(NnError::InvalidSetting(s)) if s.name == "sizes"));
    assert!(
        matches!(Architecture::new(&[3, 0, 2], Activation::Relu), Err(NnError::InvalidSetting(s)) if s.name == "sizes")
    );
}

#[test]
fn shapes_and_values_are_checked_with_messages_naming_both_shapes() {
    let mlp = Mlp::new(&[8, 16, 3], Activation::Relu, 0).unwrap();
    let mut ws = mlp.workspace(4);
    let mut out = vec![0.0; 6];
    let err = mlp.forward(&mut ws, &[0.0; 15], &mut out).unwrap_err();
    assert!(matches!(err, NnError::RaggedBatch { len: 15, width: 8, .. }));
    let err = mlp.forward(&mut ws, &[0.0; 16], &mut [0.0; 5]).unwrap_err();
    assert_eq!(err.to_string(), "outputs: expected shape (2, 3), got (5,)");
    assert!(matches!(mlp.forward(&mut ws, &[], &mut []), Err(NnError::EmptyBatch { .. })));
    assert!(matches!(
        mlp.forward(&mut ws, &[0.0; 40], &mut [0.0; 15]),
        Err(NnError::BatchTooLarge { actual: 5, capacity: 4, .. })
    ));
    let mut x = vec![0.0; 16];
    x[9] = f64::INFINITY;
    assert!(matches!(mlp.forward(&mut ws, &x, &mut out), Err(NnError::NonFinite(NonFinite { index: 9, .. }))));
    let mut grads = vec![0.0; mlp.architecture().num_params()];
    let mut y = vec![0.0; 6];
    y[0] = f64::NAN;
    assert!(matches!(
        mlp.loss_and_gradient(&mut ws, &[0.0; 16], &y, Loss::Mse, &mut grads),
        Err(NnError::NonFinite(metampc_core::NonFinite { what: "targets", .. }))
    ));
    let mut jac = vec![0.0; 3 * 8];
    assert!(matches!(mlp.input_jacobian(&mut ws, &[0.0; 7], None, &mut jac), Err(NnError::ShapeMismatch { .. })));
    let other = Architecture::new(&[8, 17, 3], Activation::Relu).unwrap();
    let mut other_ws = metampc_nn::Workspace::new(&other, 4);
    assert!(matches!(mlp.forward(&mut other_ws, &[0.0; 8], &mut [0.0; 3]), Err(NnError::ArchitectureMismatch { .. })));
    let mut fresh = mlp.workspace(2);
    assert!(matches!(mlp.backward(&mut fresh, &[0.0; 3], &mut grads, None), Err(NnError::EmptyBatch { .. })));
}

/// The batch is checked as it is copied into the workspace, so a refused batch has overwritten
/// the last one there: a backward pass after it must be refused, not computed from the mix.
#[test]
fn a_refused_batch_leaves_no_forward_pass_to_differentiate() {
    let mlp = Mlp::new(&[8, 16, 3], Activation::Relu, 0).unwrap();
    let mut ws = mlp.workspace(2);
    let mut out = vec![0.0; 6];
    let mut grads = vec![0.0; mlp.architecture().num_params()];
    mlp.forward(&mut ws, &[0.5; 16], &mut out).unwrap();
    mlp.backward(&mut ws, &[1.0; 6], &mut grads, None).unwrap();
    let mut x = vec![0.5; 16];
    x[12] = f64::NAN;
    assert!(matches!(mlp.forward(&mut ws, &x, &mut out), Err(NnError::NonFinite(NonFinite { index: 12, .. }))));
    assert!(matches!(mlp.backward(&mut ws, &[1.0; 6], &mut grads, None), Err(NnError::EmptyBatch { .. })));
    let mut jac = vec![0.0; 2 * 3 * 8];
    assert!(mlp.input_jacobians(&mut ws, &x, None, &mut jac).is_err());
    assert!(matches!(mlp.backward(&mut ws, &[1.0; 6], &mut grads, None), Err(NnError::EmptyBatch { .. })));
    assert!(grads.iter().all(|g| g.is_finite()));
}

#[test]
fn weights_never_become_non_finite() {
    let mut mlp = Mlp::new(&[2, 4, 1], Activation::Relu, 0).unwrap();
    let before = mlp.params().to_vec();
    let mut bad = before.clone();
    bad[0] = f64::NAN;
    assert!(mlp.set_params(&bad).is_err());
    assert!(Mlp::from_params(mlp.architecture().clone(), bad).is_err());
    assert!(mlp.set_params(&before[..3]).is_err());
    assert_eq!(mlp.params(), &before[..]);
    let mut grads = vec![0.0; before.len()];
    grads[2] = f64::NAN;
    let mut adam = Adam::new(AdamConfig::default()).unwrap();
    assert!(matches!(adam.step(mlp.params_mut(), &grads), Err(NnError::NonFiniteGradient { index: 2 })));
    let mut sgd = Sgd::new(SgdConfig::default()).unwrap();
    assert!(sgd.step(mlp.params_mut(), &grads).is_err());
    assert!(adam.step(mlp.params_mut(), &grads[..3]).is_err());
    assert_eq!(mlp.params(), &before[..]);
    // A fine-tuning run on a NaN batch is refused before any step.
    let mut tuner = FineTuner::new(mlp.architecture(), 4, Loss::Mse);
    let x = [0.0, f64::NAN, 1.0, 1.0];
    assert!(tuner.fit(&mut mlp, &mut adam, Samples::new(&x, &[0.0, 0.0]), 5).is_err());
    assert_eq!(mlp.params(), &before[..]);
}
