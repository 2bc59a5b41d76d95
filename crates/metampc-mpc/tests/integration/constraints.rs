//! State boxes (hard and soft) and user path constraints are honoured by the converged plan.

use metampc_dynamics::{CartPole, CartPoleParams};
use metampc_mpc::{MpcError, Ocp, PathConstraint, QpForm, RtiSettings, RtiSolver, SlackPenalty, SqpStatus};
use metampc_testing::*;

const FORMS: [QpForm; 2] = [QpForm::Condensed, QpForm::Sparse];

fn solve(ocp: Ocp, x0: &[f64], form: QpForm) -> RtiSolver<CartPole> {
    let settings = RtiSettings { qp_form: form, ..RtiSettings::default() };
    let mut s = RtiSolver::new(ocp, CartPole::new(CartPoleParams::default()).unwrap(), settings).unwrap();
    s.set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
    s.initialize(x0, &[0.0]).unwrap();
    let r = s.solve(x0).unwrap();
    assert_eq!(r.status, SqpStatus::Converged, "{r:?}");
    s
}

#[test]
fn hard_state_box_holds_on_every_stage() {
    for form in FORMS {
        let x0 = [1.0, 0.0, 0.1, 0.0];
        let free = solve(cartpole_ocp(), &x0, form);
        let peak = free.predicted_states().chunks(4).map(|x| -x[1]).fold(0.0, f64::max);
        assert!(peak > 0.25, "the unconstrained plan should move faster than the bound ({peak})");
        let bounded = solve(
            cartpole_ocp_builder()
                .state_bounds(&[f64::NEG_INFINITY, -0.2, f64::NEG_INFINITY, f64::NEG_INFINITY], &[f64::INFINITY; 4])
                .build()
                .unwrap(),
            &x0,
            form,
        );
        for (k, x) in bounded.predicted_states().chunks(4).enumerate().skip(1) {
            assert!(x[1] >= -0.2 - 1e-7, "stage {k}: velocity {} below the bound", x[1]);
        }
        let (mut up, mut lo) = (vec![0.0; 84], vec![0.0; 84]);
        bounded.state_bound_multipliers(&mut up, &mut lo).unwrap();
        assert!(lo.iter().any(|&v| v > 1e-6), "the bound should be active");
    }
}

#[test]
fn soft_state_box_is_exact_when_feasible_and_keeps_the_qp_feasible_when_not() {
    for form in FORMS {
        let x0 = [1.0, 0.0, 0.1, 0.0];
        let penalty = SlackPenalty { linear: 1e3, quadratic: 1.0 };
        let lower = [f64::NEG_INFINITY, -0.2, f64::NEG_INFINITY, f64::NEG_INFINITY];
        let soft = solve(
            cartpole_ocp_builder().soft_state_bounds(&lower, &[f64::INFINITY; 4], penalty).build().unwrap(),
            &x0,
            form,
        );
        assert_eq!(soft.soft_components(), &[1]);
        assert!(soft.slacks().iter().all(|&s| s < 1e-6), "exact penalty: no slack needed ({:?})", soft.slacks());
        for x in soft.predicted_states().chunks(4).skip(1) {
            assert!(x[1] >= -0.2 - 1e-6);
        }
        assert!(soft.predicted_states().chunks(4).skip(1).any(|x| (x[1] + 0.2).abs() < 1e-6), "active soft bound");
        // Start already beyond the bound: a hard box would be infeasible at stage 1; the soft box
        // returns a plan with positive slack.
        let x0 = [1.0, -2.0, 0.1, 0.0];
        let soft = solve(
            cartpole_ocp_builder().soft_state_bounds(&lower, &[f64::INFINITY; 4], penalty).build().unwrap(),
            &x0,
            form,
        );
        assert!(soft.slacks()[0] > 0.1, "slack at stage 1: {}", soft.slacks()[0]);
    }
}

/// `g(x, u) = [u - 1, -0.1 - p]`: force at most 1 N and cart position at least -0.1.
struct ForceAndPosition;

impl PathConstraint for ForceAndPosition {
    fn dim(&self) -> usize {
        2
    }
    fn eval(
        &mut self,
        x: &[f64],
        u: &[f64],
        g: &mut [f64],
        dgdx: &mut [f64],
        dgdu: &mut [f64],
    ) -> Result<(), MpcError> {
        g[0] = u[0] - 1.0;
        g[1] = -0.1 - x[0];
        dgdx.copy_from_slice(&[0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0]);
        dgdu.copy_from_slice(&[1.0, 0.0]);
        Ok(())
    }
}

#[test]
fn user_path_constraints_hold() {
    for form in FORMS {
        let mut s = RtiSolver::with_constraint(
            cartpole_ocp(),
            CartPole::new(CartPoleParams::default()).unwrap(),
            Box::new(ForceAndPosition),
            RtiSettings { qp_form: form, ..RtiSettings::default() },
        )
        .unwrap();
        // Reference beyond the position bound so that the constraint binds.
        s.set_constant_reference(&[-1.0, 0.0, 0.0, 0.0], &[0.0]).unwrap();
        s.initialize(&[0.0, 0.0, 0.0, 0.0], &[0.0]).unwrap();
        let r = s.solve(&[0.0, 0.0, 0.0, 0.0]).unwrap();
        assert_eq!(r.status, SqpStatus::Converged);
        let (xs, us) = (s.predicted_states().to_vec(), s.predicted_inputs().to_vec());
        for k in 0..20 {
            assert!(us[k] <= 1.0 + 1e-7, "force {} at stage {k}", us[k]);
            if k > 0 {
                assert!(xs[k * 4] >= -0.1 - 1e-7, "position {} at stage {k}", xs[k * 4]);
            }
        }
        let lowest = xs.chunks(4).take(20).map(|x| x[0]).fold(f64::INFINITY, f64::min);
        assert!((lowest + 0.1).abs() < 1e-5, "the position constraint should be active (lowest {lowest})");
        assert!(us.iter().any(|&u| (u - 1.0).abs() < 1e-5), "the force constraint should be active ({us:?})");
    }
}

#[test]
fn invalid_problems_are_refused() {
    assert!(matches!(cartpole_ocp_builder().horizon(0).build(), Err(MpcError::InvalidSetting(_))));
    assert!(cartpole_ocp_builder().dt(-0.1).build().is_err());
    assert!(cartpole_ocp_builder().state_weight(&[1.0, 2.0, 3.0, 4.0]).build().is_err(), "wrong size");
    assert!(cartpole_ocp_builder().state_weight_diag(&[1.0, -1.0, 1.0, 1.0]).build().is_err(), "not PSD");
    let mut asym = metampc_mpc::diag(&[1.0; 4]);
    asym[1] = 0.5;
    assert!(cartpole_ocp_builder().state_weight(&asym).build().is_err(), "not symmetric");
    assert!(cartpole_ocp_builder().input_bounds(&[1.0], &[-1.0]).build().is_err());
    assert!(cartpole_ocp_builder().input_bounds(&[f64::NAN], &[1.0]).build().is_err());
    assert!(
        cartpole_ocp_builder()
            .soft_state_bounds(&[0.0; 4], &[1.0; 4], SlackPenalty { linear: 0.0, quadratic: 0.0 })
            .build()
            .is_err()
    );
    let quad = metampc_dynamics::Quadrotor::new(metampc_dynamics::QuadrotorParams::default()).unwrap();
    assert!(RtiSolver::new(cartpole_ocp(), quad, RtiSettings::default()).is_err(), "dimension mismatch");
}
