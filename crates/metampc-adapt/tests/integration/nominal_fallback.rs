//! A learned model that fails (here: weights that overflow to infinity) does not leave the
//! controller falling back on a stale plan: the same step is solved on the nominal model, the
//! report says so, and the learned model returns once the adapter delivers new weights.

use metampc_adapt::{AdaptiveController, ControllerSettings, ModelInUse, UpdateMode, UpdateSchedule};
use metampc_dynamics::CartPole;
use metampc_mpc::{QpFailure, SolverStatus};
use metampc_testing::{cartpole_controller, small_adapter};

fn controller(schedule: UpdateSchedule) -> AdaptiveController<CartPole> {
    let adapter = small_adapter(schedule, UpdateMode::Inline);
    let mut c = cartpole_controller(ControllerSettings { adapter, ..ControllerSettings::default() });
    c.solver_mut().set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
    c
}

/// Weights of 1e150: the network's output overflows to infinity for any input.
fn break_the_solvers_network(c: &mut AdaptiveController<CartPole>) {
    let n = c.solver().dynamics().mlp().architecture().num_params();
    c.solver_mut().dynamics_mut().set_weights(&vec![1e150; n]).unwrap();
}

fn state(k: usize) -> [f64; 4] {
    let t = k as f64 * 0.02;
    [0.2 * t.cos(), -0.1 * t.sin(), 0.05 * t.cos(), 0.0]
}

#[test]
fn a_failing_learned_model_degrades_to_the_nominal_one_and_says_so() {
    let mut c = controller(UpdateSchedule::Manual);
    c.start_episode(&state(0), &[0.0]).unwrap();
    break_the_solvers_network(&mut c);
    assert_eq!(c.model_in_use(), ModelInUse::Learned);
    let mut u = [0.0];
    let first = c.step(&state(0), &mut u).unwrap();
    assert_eq!(first.model, ModelInUse::Nominal);
    assert!(matches!(first.learned_failure, Some(QpFailure::LinearizationFailed)), "{first:?}");
    assert_eq!(first.mpc.status, SolverStatus::Solved, "the nominal model solves the same step");
    assert!(u[0].is_finite() && u[0].abs() <= 10.0);
    // It stays on the nominal model (no new weights under a manual schedule), with no new failure.
    for k in 1..20 {
        let r = c.step(&state(k), &mut u).unwrap();
        assert_eq!((r.model, r.learned_failure, r.mpc.status), (ModelInUse::Nominal, None, SolverStatus::Solved));
    }
    assert_eq!(c.model_in_use(), ModelInUse::Nominal);
    // Turned off, the controller is back on its (still broken) learned model and falls back.
    c.set_nominal_fallback(false);
    assert_eq!(c.model_in_use(), ModelInUse::Learned);
    let r = c.step(&state(20), &mut u).unwrap();
    assert_eq!(r.model, ModelInUse::Learned);
    assert_eq!(r.learned_failure, None);
    assert!(matches!(r.mpc.status, SolverStatus::Fallback(_)), "{r:?}");
    assert!(u[0].is_finite());
}

#[test]
fn new_weights_bring_the_learned_model_back() {
    // The adapter's copy of the network is fine; only the solver's is broken. Its first accepted
    // update delivers good weights, and the controller returns to the learned model with them.
    let mut c = controller(UpdateSchedule::EveryStep);
    c.start_episode(&state(0), &[0.0]).unwrap();
    break_the_solvers_network(&mut c);
    let mut u = [0.0];
    let mut back_at = None;
    for k in 0..60 {
        let r = c.step(&state(k), &mut u).unwrap();
        assert!(u[0].is_finite());
        if r.adaptation.weights_arrived {
            assert_eq!(r.model, ModelInUse::Learned, "step {k}: {r:?}");
            assert!(r.mpc.status.is_solved(), "step {k}: {r:?}");
            back_at = Some(k);
            break;
        }
        assert_eq!(r.model, ModelInUse::Nominal, "step {k}");
        assert_eq!(r.learned_failure.is_some(), k == 0, "step {k}");
    }
    let k = back_at.expect("an update was accepted and its weights arrived");
    assert!(k > 10, "not before a batch of samples existed: {k}");
    assert_eq!(c.model_in_use(), ModelInUse::Learned);
}
