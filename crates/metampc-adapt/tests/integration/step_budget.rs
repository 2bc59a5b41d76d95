//! The controller's step budget (`RtiSettings::step_budget`): a budget that fits changes
//! nothing, the retry on the nominal model runs within the same budget, and a step that ran
//! out of budget is not taken as a failure of the learned model. (That every step keeps to its
//! budget on every QP form is metampc-mpc's `tests/deadline.rs`.)

use metampc_adapt::{AdaptiveController, ControllerSettings, ModelInUse, UpdateMode, UpdateSchedule};
use metampc_dynamics::CartPole;
use metampc_mpc::{QpFailure, RtiSettings, SolverStatus};
use metampc_testing::{cartpole_controller, small_adapter};

fn controller(step_budget: f64) -> AdaptiveController<CartPole> {
    let adapter = small_adapter(UpdateSchedule::Manual, UpdateMode::Inline);
    let rti = RtiSettings { step_budget, ..RtiSettings::default() };
    let mut c = cartpole_controller(ControllerSettings { adapter, rti, ..ControllerSettings::default() });
    c.solver_mut().set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
    c.start_episode(&state(0), &[0.0]).unwrap();
    c
}

fn state(k: usize) -> [f64; 4] {
    let t = k as f64 * 0.02;
    [0.2 * t.cos(), -0.1 * t.sin(), 0.05 * t.cos(), 0.0]
}

#[test]
fn a_budget_that_fits_gives_the_same_inputs_as_none() {
    let (mut free, mut budgeted) = (controller(f64::INFINITY), controller(10.0));
    let (mut u, mut v) = ([0.0], [0.0]);
    for k in 0..30 {
        let a = free.step(&state(k), &mut u).unwrap();
        let b = budgeted.step(&state(k), &mut v).unwrap();
        assert_eq!(u[0].to_bits(), v[0].to_bits(), "step {k}");
        assert_eq!(a.mpc.status, b.mpc.status);
        assert!(!a.mpc.out_of_budget && !b.mpc.out_of_budget);
    }
}

#[test]
fn the_nominal_retry_runs_within_the_budget() {
    // Weights of 1e150 make the learned linearization non-finite: a failure of the model, so
    // the step is retried on the nominal model, which has time to solve it.
    let mut c = controller(10.0);
    let n = c.solver().dynamics().mlp().architecture().num_params();
    c.solver_mut().dynamics_mut().set_weights(&vec![1e150; n]).unwrap();
    let mut u = [0.0];
    let r = c.step(&state(0), &mut u).unwrap();
    assert_eq!((r.model, r.learned_failure), (ModelInUse::Nominal, Some(QpFailure::LinearizationFailed)));
    assert_eq!(r.mpc.status, SolverStatus::Solved);
    assert!(!r.mpc.out_of_budget);
}

#[test]
fn running_out_of_budget_is_not_a_failure_of_the_learned_model() {
    // A nanosecond: every step runs out before its linearization starts. The input comes from
    // the held plan, the controller stays on its learned model, and nothing is retried.
    let mut c = controller(1e-9);
    let mut u = [0.0];
    for k in 0..10 {
        let r = c.step(&state(k), &mut u).unwrap();
        assert_eq!(r.mpc.status, SolverStatus::Fallback(QpFailure::MaxTime), "step {k}");
        assert!(r.mpc.out_of_budget && r.mpc.qp_iterations == 0, "{r:?}");
        assert_eq!((r.model, r.learned_failure), (ModelInUse::Learned, None));
        assert!(u[0].is_finite() && u[0].abs() <= 10.0);
    }
    assert_eq!(c.model_in_use(), ModelInUse::Learned);
}
