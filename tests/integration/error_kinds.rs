//! Every crate's error answers `kind()` with the kind of failure it is, through its nesting:
//! the errors below come from real calls (wrong shapes, bad settings, corrupted and missing
//! files, a failing model, an interrupt), and the composed ones carry the kind of the error
//! they wrap. The Python bindings raise one class per kind (`python/src/errors.rs`), so these
//! are the classes Python users see.

use metampc::core::interrupt::Flag;
use metampc::core::{ErrorKind, Interrupted};
use metampc::prelude::*;

fn tmp(name: &str) -> std::path::PathBuf {
    metampc_testing::scratch_path("error-kinds", name)
}

#[test]
fn the_neural_core_errors_have_their_kinds() {
    let arch = Mlp::<f64>::new(&[3], Activation::Tanh, 0).unwrap_err();
    assert_eq!(arch.kind(), ErrorKind::Configuration, "{arch}");

    let mlp = Mlp::new(&[2, 4, 1], Activation::Tanh, 0).unwrap();
    let mut ws = mlp.workspace(1);
    let mut y = [0.0];
    let shape = mlp.forward(&mut ws, &[0.0; 3], &mut y).unwrap_err();
    assert_eq!(shape.kind(), ErrorKind::BadInput, "{shape}");
    let nan = mlp.forward(&mut ws, &[f64::NAN, 0.0], &mut y).unwrap_err();
    assert_eq!(nan.kind(), ErrorKind::BadInput, "{nan}");

    let missing = metampc::nn::io::load(tmp("missing.safetensors")).unwrap_err();
    assert_eq!(missing.kind(), ErrorKind::Io, "{missing}");
    let path = tmp("corrupted.safetensors");
    metampc::nn::io::save(&mlp, &path).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let corrupted = metampc::nn::io::load(&path).unwrap_err();
    assert_eq!(corrupted.kind(), ErrorKind::WeightsFile, "{corrupted}");

    let flag = Flag::new();
    flag.set();
    let mut tuner = FineTuner::new(mlp.architecture(), 1, Loss::Mse);
    let mut net = mlp.clone();
    let mut adam = Adam::new(AdamConfig::default()).unwrap();
    let stopped =
        tuner.fit_interruptible(&mut net, &mut adam, Samples::new(&[0.1, 0.2], &[0.3]), 5, &flag).unwrap_err();
    assert_eq!(stopped.kind(), ErrorKind::Interrupted, "{stopped}");
}

#[test]
fn the_control_stack_errors_have_their_kinds() {
    let horizon = Ocp::builder(2, 1).horizon(0).build().unwrap_err();
    assert_eq!(horizon.kind(), ErrorKind::Configuration, "{horizon}");

    let params = CartPoleParams { pole_mass: -1.0, ..CartPoleParams::default() };
    let physical = CartPole::new(params).unwrap_err();
    assert_eq!(physical.kind(), ErrorKind::Configuration, "{physical}");

    let mut model = CartPole::new(CartPoleParams::default()).unwrap();
    let mut xdot = [0.0; 4];
    let shape = model.eval(&[0.0; 3], &[0.0], &mut xdot).unwrap_err();
    assert_eq!(shape.kind(), ErrorKind::BadInput, "{shape}");
}

#[test]
fn composed_errors_carry_the_kind_they_wrap() {
    use metampc::adapt::AdaptError;
    use metampc::dynamics::DynamicsError;
    use metampc::experiments::ExperimentError;
    use metampc::mpc::MpcError;
    use metampc::nn::NnError;

    let weights = NnError::InvalidWeights("truncated".into());
    let model_failed = DynamicsError::Model("the user's model raised".into());
    let cases: Vec<(ErrorKind, ExperimentError)> = vec![
        (ErrorKind::WeightsFile, ExperimentError::from(AdaptError::from(weights))),
        (ErrorKind::Solver, ExperimentError::from(MpcError::from(model_failed))),
        (ErrorKind::Interrupted, ExperimentError::from(AdaptError::from(MpcError::from(Interrupted)))),
        (ErrorKind::Solver, ExperimentError::from(MpcError::QpSetup("singular".into()))),
        (ErrorKind::WeightsFile, ExperimentError::Data("ragged task".into())),
    ];
    for (kind, error) in cases {
        assert_eq!(error.kind(), kind, "{error}");
    }
    // Every kind is reached by some error above or in the tests before.
    assert_eq!(ErrorKind::ALL.len(), 6);
}
