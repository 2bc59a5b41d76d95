//! Solver settings: the automatic QP form, validation, and equilibration (off by default: Clarabel
//! would keep the first QP's scaling across every in-place update; the real-time and the offline
//! QPs must agree on it).

use metampc_mpc::{MpcError, QpForm, QpSettings, RtiSettings, SqpStatus};
use metampc_testing::*;

#[test]
fn auto_form_is_riccati_for_boxes_and_condenses_small_input_horizons_only() {
    // The paper's sizes: cart-pole (4 states, 1 input) condensed, quadrotor (6, 2) sparse, N = 20.
    assert_eq!(QpForm::Auto.resolve(4, 1, 20), QpForm::Condensed);
    assert_eq!(QpForm::Auto.resolve(6, 2, 20), QpForm::Sparse);
    // The dense condensed Hessian grows as (N m)^3, the banded sparse KKT system as N.
    assert_eq!(QpForm::Auto.resolve(6, 2, 10), QpForm::Condensed);
    assert_eq!(QpForm::Auto.resolve(4, 1, 60), QpForm::Sparse);
    assert_eq!(QpForm::Sparse.resolve(4, 1, 20), QpForm::Sparse);
    assert_eq!(QpForm::Condensed.resolve(6, 2, 60), QpForm::Condensed);
    // The paper's problems have input boxes only: the structured path takes both.
    assert_eq!(cartpole_solver(RtiSettings::default()).qp_form(), QpForm::Riccati);
    assert_eq!(quadrotor_solver(RtiSettings::default()).qp_form(), QpForm::Riccati);
    assert_eq!(QpForm::Auto.resolve_for(&cartpole_ocp(), 0), QpForm::Riccati);
    assert_eq!(QpForm::Auto.resolve_for(&cartpole_ocp(), 1), QpForm::Condensed);
    assert_eq!(QpForm::Sparse.resolve_for(&cartpole_ocp(), 0), QpForm::Sparse);
}

#[test]
fn bad_settings_are_errors() {
    let bad = |settings: RtiSettings| match settings.validate() {
        Err(MpcError::InvalidSetting(e)) => e.name,
        other => panic!("expected InvalidSetting, got {other:?}"),
    };
    let rt = QpSettings::real_time();
    let mut scaled = rt;
    scaled.clarabel.equilibrate = true;
    assert_eq!(bad(RtiSettings { qp: QpSettings { tolerance: 0.0, ..rt }, ..RtiSettings::default() }), "qp tolerance");
    assert_eq!(
        bad(RtiSettings { qp: QpSettings { max_iterations: 0, ..rt }, ..RtiSettings::default() }),
        "qp max_iterations"
    );
    assert_eq!(bad(RtiSettings { sqp_tolerance: f64::NAN, ..RtiSettings::default() }), "sqp_tolerance");
    // One Clarabel solver serves the real-time and the offline QPs; its scaling is fixed when built.
    assert_eq!(bad(RtiSettings { qp: scaled, ..RtiSettings::default() }), "qp equilibrate");
    let params = metampc_dynamics::QuadrotorParams::default();
    let err = metampc_mpc::RtiSolver::new(
        quadrotor_ocp(&params),
        metampc_dynamics::Quadrotor::new(params).unwrap(),
        RtiSettings { qp: scaled, ..RtiSettings::default() },
    )
    .err()
    .expect("mismatched equilibration must be refused");
    assert!(err.to_string().contains("equilibrate"), "{err}");
}

#[test]
fn equilibrated_and_unscaled_qps_reach_the_same_solution() {
    let mut equilibrated = RtiSettings::default();
    equilibrated.qp.clarabel.equilibrate = true;
    equilibrated.offline_qp.clarabel.equilibrate = true;
    let x0 = [0.8, 0.05, 0.6, -0.05, 0.15, 0.0]; // the KKT test's state
    let mut plans = Vec::new();
    for settings in [RtiSettings::default(), equilibrated] {
        for form in [QpForm::Condensed, QpForm::Sparse] {
            let mut s = quadrotor_solver(RtiSettings { qp_form: form, ..settings });
            let report = s.solve(&x0).unwrap();
            assert_eq!(report.status, SqpStatus::Converged, "{form:?} {settings:?}: {report:?}");
            plans.push(s.predicted_inputs().to_vec());
        }
    }
    for plan in &plans[1..] {
        let gap = plan.iter().zip(&plans[0]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(gap < 1e-7, "plans differ by {gap:.2e}");
    }
}

#[test]
fn stage_weights_scale_by_dt_and_the_terminal_weight_stays() {
    let mut ocp = cartpole_ocp();
    let (q, r, qn) = (ocp.state_weight().to_vec(), ocp.input_weight().to_vec(), ocp.terminal_weight().to_vec());
    ocp.scale_stage_weights(0.05).unwrap();
    let scaled = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| *x == 0.05 * y);
    assert!(scaled(ocp.state_weight(), &q) && scaled(ocp.input_weight(), &r));
    assert_eq!(ocp.terminal_weight(), qn.as_slice());
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(ocp.scale_stage_weights(bad).is_err(), "{bad}");
    }
}
