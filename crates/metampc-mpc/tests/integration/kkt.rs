//! The converged `solve(x0)` satisfies the KKT conditions of the NLP on the paper's cart-pole and
//! quadrotor problems, and RTI iterated to convergence reaches the same solution.
//!
//! The check is independent of the QP: the dynamics multipliers come from the NLP's adjoint
//! recursion `lambda_N = 2 Q_N (x_N - xr_N)`, `lambda_k = 2 Q (x_k - xr_k) + A_k^T lambda_{k+1}`
//! (stationarity in the states), and the input-bound multipliers `mu` from the solver are then
//! checked in stationarity in the inputs, `2 R (u_k - ur_k) + B_k^T lambda_{k+1} + mu+ - mu- = 0`,
//! in sign, and in complementarity; primal feasibility is re-simulated with RK4.

use metampc_dynamics::Dynamics;
use metampc_mpc::{QpForm, QpSettings, RtiSettings, RtiSolver, SolverStatus, SqpStatus, WarmStart};
use metampc_testing::*;

struct Kkt {
    stationarity: f64,
    scale: f64,
    dynamics: f64,
    bounds: f64,
    dual_sign: f64,
    complementarity: f64,
}

fn kkt<D: Dynamics>(solver: &mut RtiSolver<D>, x0: &[f64]) -> Kkt {
    let ocp = solver.ocp().clone();
    let (n, m, horizon) = (ocp.state_dim(), ocp.input_dim(), ocp.horizon());
    let xs = solver.predicted_states().to_vec();
    let us = solver.predicted_inputs().to_vec();
    let (xr, ur) = (solver.state_reference().to_vec(), solver.input_reference().to_vec());
    let (mut mu_up, mut mu_lo) = (vec![0.0; horizon * m], vec![0.0; horizon * m]);
    solver.input_bound_multipliers(&mut mu_up, &mut mu_lo).unwrap();
    let (rk4, model) = solver.integrator();
    let (mut phi, mut a, mut b) = (vec![0.0; horizon * n], vec![0.0; horizon * n * n], vec![0.0; horizon * n * m]);
    rk4.step_batch_with_sensitivities(model, &xs[..horizon * n], &us, ocp.dt(), &mut phi, &mut a, &mut b).unwrap();
    let mut dynamics = (0..n).map(|i| (xs[i] - x0[i]).abs()).fold(0.0, f64::max);
    for i in 0..horizon * n {
        dynamics = dynamics.max((phi[i] - xs[n + i]).abs());
    }
    let grad = |w: &[f64], v: &[f64], r: &[f64], d: usize| -> Vec<f64> {
        (0..d).map(|i| 2.0 * (0..d).map(|j| w[i * d + j] * (v[j] - r[j])).sum::<f64>()).collect()
    };
    let mut lambda = grad(ocp.terminal_weight(), &xs[horizon * n..], &xr[horizon * n..], n);
    let (mut stationarity, mut scale) = (0.0f64, 1.0f64);
    let (mut bounds, mut dual_sign, mut complementarity) = (0.0f64, 0.0f64, 0.0f64);
    for k in (0..horizon).rev() {
        let gu = grad(ocp.input_weight(), &us[k * m..(k + 1) * m], &ur[k * m..(k + 1) * m], m);
        for j in 0..m {
            let bt_lambda: f64 = (0..n).map(|i| b[k * n * m + i * m + j] * lambda[i]).sum();
            let (up, lo) = (mu_up[k * m + j], mu_lo[k * m + j]);
            stationarity = stationarity.max((gu[j] + bt_lambda + up - lo).abs());
            scale = scale.max(gu[j].abs()).max(bt_lambda.abs());
            let u = us[k * m + j];
            let (umin, umax) = (ocp.input_lower()[j], ocp.input_upper()[j]);
            bounds = bounds.max(u - umax).max(umin - u);
            dual_sign = dual_sign.max(-up).max(-lo);
            complementarity = complementarity.max((up * (umax - u)).abs()).max((lo * (u - umin)).abs());
        }
        if k > 0 {
            let gx = grad(ocp.state_weight(), &xs[k * n..(k + 1) * n], &xr[k * n..(k + 1) * n], n);
            lambda =
                (0..n).map(|p| gx[p] + (0..n).map(|i| a[k * n * n + i * n + p] * lambda[i]).sum::<f64>()).collect();
        }
    }
    Kkt { stationarity, scale, dynamics, bounds, dual_sign, complementarity }
}

fn assert_kkt(name: &str, k: &Kkt) {
    println!(
        "{name}: stationarity {:.2e} (gradient scale {:.2e}), dynamics {:.2e}, bounds {:.2e}, dual sign {:.2e}, complementarity {:.2e}",
        k.stationarity, k.scale, k.dynamics, k.bounds, k.dual_sign, k.complementarity
    );
    assert!(k.stationarity <= 1e-6 * k.scale, "{name}: stationarity {:e} (scale {:e})", k.stationarity, k.scale);
    assert!(k.dynamics <= 1e-6, "{name}: dynamics residual {:e}", k.dynamics);
    assert!(k.bounds <= 1e-6, "{name}: bound violation {:e}", k.bounds);
    assert!(k.dual_sign <= 1e-6 * k.scale, "{name}: negative multiplier {:e}", k.dual_sign);
    assert!(k.complementarity <= 1e-6 * k.scale, "{name}: complementarity {:e}", k.complementarity);
}

fn check_problem<D: Dynamics>(
    name: &str,
    mut make: impl FnMut(RtiSettings) -> RtiSolver<D>,
    x0: &[f64],
    u_guess: &[f64],
    expect_active: bool,
) {
    for form in [QpForm::Condensed, QpForm::Sparse, QpForm::Riccati] {
        check_form(&format!("{name} ({form:?})"), &mut make, form, x0, u_guess, expect_active);
    }
}

fn check_form<D: Dynamics>(
    name: &str,
    make: &mut impl FnMut(RtiSettings) -> RtiSolver<D>,
    form: QpForm,
    x0: &[f64],
    u_guess: &[f64],
    expect_active: bool,
) {
    let mut sqp = make(RtiSettings { qp_form: form, ..RtiSettings::default() });
    assert_eq!(sqp.qp_form(), form);
    sqp.initialize(x0, u_guess).unwrap();
    let report = sqp.solve(x0).unwrap();
    assert_eq!(report.status, SqpStatus::Converged, "{name}: {report:?}");
    let k = kkt(&mut sqp, x0);
    assert_kkt(name, &k);
    if expect_active {
        let (mut up, mut lo) = (vec![0.0; sqp.predicted_inputs().len()], vec![0.0; sqp.predicted_inputs().len()]);
        sqp.input_bound_multipliers(&mut up, &mut lo).unwrap();
        assert!(up.iter().chain(&lo).any(|&v| v > 1e-3), "{name}: the test should have active input bounds");
    }
    // RTI (one SQP step per call, no shift) iterated on the same problem reaches the same point.
    // The same QP accuracy as the SQP, so that the two fixed points are comparable.
    let mut rti = make(RtiSettings {
        warm_start: WarmStart::Keep,
        qp: QpSettings::accurate(),
        qp_form: form,
        ..RtiSettings::default()
    });
    rti.initialize(x0, u_guess).unwrap();
    let mut u0 = vec![0.0; u_guess.len()];
    let mut iterations = 0;
    let mut previous = rti.predicted_inputs().to_vec();
    for _ in 0..200 {
        rti.prepare().unwrap();
        let r = rti.feedback(x0, &mut u0).unwrap();
        assert!(r.status.is_solved(), "{name}: RTI iteration failed: {r:?}");
        iterations += 1;
        let change = rti.predicted_inputs().iter().zip(&previous).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        previous = rti.predicted_inputs().to_vec();
        if change < 1e-10 {
            break;
        }
    }
    let du = rti.predicted_inputs().iter().zip(sqp.predicted_inputs()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let dx = rti.predicted_states().iter().zip(sqp.predicted_states()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    println!("{name}: RTI converged in {iterations} iterations; |du| {du:.1e}, |dx| {dx:.1e} from the SQP solution");
    assert!(du <= 1e-7 && dx <= 1e-6, "{name}: RTI fixed point differs: du {du:e}, dx {dx:e}");
    assert!(matches!(rti.last_report().unwrap().status, SolverStatus::Solved | SolverStatus::SolvedInaccurate));
}

#[test]
fn cartpole_kkt_and_rti_fixed_point() {
    check_problem("cart-pole", cartpole_solver, &[2.0, 0.1, 0.2, 0.1], &[0.0], true);
    check_problem("cart-pole, small state", cartpole_solver, &[0.1, 0.0, 0.05, 0.0], &[0.0], false);
}

#[test]
fn quadrotor_kkt_and_rti_fixed_point() {
    let hover = metampc_dynamics::QuadrotorParams::default().hover_thrust();
    check_problem("quadrotor", quadrotor_solver, &[0.8, 0.05, 0.6, -0.05, 0.15, 0.0], &[hover, hover], true);
    check_problem(
        "quadrotor, near hover",
        quadrotor_solver,
        &[0.05, 0.0, 0.95, 0.0, 0.02, 0.0],
        &[hover, hover],
        false,
    );
}
