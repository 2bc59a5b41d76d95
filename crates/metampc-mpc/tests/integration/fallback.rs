//! Faults: an infeasible or failing QP gives the shifted previous plan, clamped, with the right
//! status; bad measurements and references are errors, not solves.

use metampc_core::NonFinite;
use metampc_dynamics::{CartPole, CartPoleParams, Dynamics, DynamicsError};
use metampc_mpc::{InitialPlan, MpcError, Ocp, QpFailure, QpForm, QpSettings, RtiSettings, RtiSolver, SolverStatus};
use metampc_testing::*;

fn bounded_solver(settings: RtiSettings) -> RtiSolver<CartPole> {
    // A hard bound on the cart velocity: a measured velocity far beyond it is infeasible.
    let ocp = Ocp::builder(4, 1)
        .state_weight_diag(&[5.0, 0.1, 5.0, 0.1])
        .input_weight_diag(&[0.1])
        .input_bounds(&[-10.0], &[10.0])
        .state_bounds(
            &[f64::NEG_INFINITY, -1.0, f64::NEG_INFINITY, f64::NEG_INFINITY],
            &[f64::INFINITY, 1.0, f64::INFINITY, f64::INFINITY],
        )
        .build()
        .unwrap();
    let mut s = RtiSolver::new(ocp, CartPole::new(CartPoleParams::default()).unwrap(), settings).unwrap();
    s.set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
    s
}

#[test]
fn an_infeasible_qp_returns_the_shifted_plan_clamped() {
    for form in [QpForm::Condensed, QpForm::Sparse] {
        let mut s = bounded_solver(RtiSettings { qp_form: form, ..RtiSettings::default() });
        let x0 = [0.5, 0.0, 0.1, 0.0];
        s.initialize(&x0, &[0.0]).unwrap();
        let mut u = [0.0];
        let good = s.step(&x0, &mut u).unwrap();
        assert!(good.status.is_solved());
        let plan = s.predicted_inputs().to_vec();
        // Now the measured velocity is 5 m/s: stage 1 cannot get back below 1 m/s.
        let report = s.step(&[0.5, 5.0, 0.1, 0.0], &mut u).unwrap();
        assert_eq!(report.status, SolverStatus::Fallback(QpFailure::PrimalInfeasible));
        let mut expected: Vec<f64> = plan[1..].to_vec();
        expected.push(plan[19]);
        for v in &mut expected {
            *v = v.clamp(-10.0, 10.0);
        }
        assert_eq!(s.predicted_inputs(), &expected[..]);
        assert_eq!(u[0], expected[0]);
        assert!(u[0].is_finite() && (-10.0..=10.0).contains(&u[0]));
        // The controller recovers once the state is feasible again.
        let back = s.step(&[0.5, 0.2, 0.1, 0.0], &mut u).unwrap();
        assert!(back.status.is_solved(), "{back:?}");
    }
}

#[test]
fn a_qp_out_of_iterations_falls_back() {
    let qp = QpSettings { max_iterations: 1, ..QpSettings::real_time() };
    let mut s = cartpole_solver(RtiSettings { qp, qp_form: QpForm::Sparse, ..RtiSettings::default() });
    let x0 = [1.0, 0.0, 0.15, 0.0];
    s.initialize(&x0, &[0.0]).unwrap();
    let mut u = [f64::NAN];
    let r = s.step(&x0, &mut u).unwrap();
    assert_eq!(r.status, SolverStatus::Fallback(QpFailure::MaxIterations));
    assert_eq!(u[0], 0.0, "the initial guess's first input");
}

#[test]
fn feedback_without_prepare_falls_back() {
    let mut s = cartpole_solver(RtiSettings::default());
    s.initialize(&[0.1, 0.0, 0.0, 0.0], &[1.0]).unwrap();
    let mut u = [0.0];
    let r = s.feedback(&[0.1, 0.0, 0.0, 0.0], &mut u).unwrap();
    assert_eq!(r.status, SolverStatus::Fallback(QpFailure::NotPrepared));
    assert_eq!(u[0], 1.0);
}

/// Dynamics that fail once switched on, as a user model might.
struct Flaky {
    inner: CartPole,
    fail: bool,
}

impl Dynamics for Flaky {
    fn state_dim(&self) -> usize {
        4
    }
    fn input_dim(&self) -> usize {
        1
    }
    fn eval(&mut self, x: &[f64], u: &[f64], f: &mut [f64]) -> Result<(), DynamicsError> {
        if self.fail {
            return Err(DynamicsError::Model("sensor model crashed".into()));
        }
        self.inner.eval(x, u, f)
    }
    fn eval_with_jacobians(
        &mut self,
        x: &[f64],
        u: &[f64],
        f: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> Result<(), DynamicsError> {
        if self.fail {
            f.fill(f64::NAN);
            return Ok(());
        }
        self.inner.eval_with_jacobians(x, u, f, a, b)
    }
}

#[test]
fn a_failing_model_gives_a_fallback_not_a_crash() {
    let model = Flaky { inner: CartPole::new(CartPoleParams::default()).unwrap(), fail: false };
    let mut s = RtiSolver::new(cartpole_ocp(), model, RtiSettings::default()).unwrap();
    s.set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
    let x0 = [0.3, 0.0, 0.05, 0.0];
    s.initialize(&x0, &[0.0]).unwrap();
    let mut u = [0.0];
    assert!(s.step(&x0, &mut u).unwrap().status.is_solved());
    s.dynamics_mut().fail = true;
    let r = s.step(&x0, &mut u).unwrap();
    assert_eq!(r.status, SolverStatus::Fallback(QpFailure::LinearizationFailed));
    assert!(u[0].is_finite());
    assert!(matches!(s.prepare(), Err(MpcError::Dynamics(_))));
}

#[test]
fn initializing_with_a_failing_model_holds_the_state_instead_of_erring() {
    // A learned model gone wild between episodes: the rollout of the initial guess fails.
    let model = Flaky { inner: CartPole::new(CartPoleParams::default()).unwrap(), fail: true };
    let settings = RtiSettings { initial_plan: InitialPlan::Rollout, ..RtiSettings::default() };
    let mut s = RtiSolver::new(cartpole_ocp(), model, settings).unwrap();
    s.set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
    let x0 = [0.3, 0.0, 0.05, 0.0];
    s.initialize(&x0, &[0.5]).unwrap();
    for k in 0..=20 {
        assert_eq!(&s.predicted_states()[k * 4..(k + 1) * 4], &x0, "stage {k}");
    }
    assert!(s.predicted_inputs().iter().all(|&v| v == 0.5));
    let mut u = [0.0];
    let r = s.step(&x0, &mut u).unwrap();
    assert_eq!(r.status, SolverStatus::Fallback(QpFailure::LinearizationFailed));
    assert!(u[0].is_finite());
    // Once the model works again, so does the controller, from the held guess.
    s.dynamics_mut().fail = false;
    s.initialize(&x0, &[0.0]).unwrap();
    assert!(s.step(&x0, &mut u).unwrap().status.is_solved());
}

#[test]
fn non_finite_measurements_and_references_are_errors() {
    let mut s = cartpole_solver(RtiSettings::default());
    s.initialize(&[0.1, 0.0, 0.0, 0.0], &[0.0]).unwrap();
    s.prepare().unwrap();
    let mut u = [0.0];
    assert!(matches!(
        s.feedback(&[0.1, f64::NAN, 0.0, 0.0], &mut u),
        Err(MpcError::NonFinite(NonFinite { what: "x0", index: 1 }))
    ));
    assert!(matches!(s.feedback(&[0.1, 0.0, 0.0], &mut u), Err(MpcError::ShapeMismatch(_))));
    assert!(matches!(s.set_constant_reference(&[0.0, f64::INFINITY, 0.0, 0.0], &[0.0]), Err(MpcError::NonFinite(_))));
    let mut r = vec![0.0; 21 * 4];
    r[17] = f64::NAN;
    assert!(s.set_state_reference(&r).is_err());
    assert!(s.set_state_reference(&r[..20]).is_err());
    assert!(s.initialize(&[f64::NAN; 4], &[0.0]).is_err());
}
