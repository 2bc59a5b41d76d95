//! RK4: exact sensitivities against finite differences (one and several substeps, with an MLP
//! inside), batches against single intervals, and fourth-order convergence.

use metampc_core::Rng;
use metampc_dynamics::{
    CartPole, CartPoleParams, Dynamics, Quadrotor, QuadrotorParams, Rk4, VanDerPol, VanDerPolParams,
};
use metampc_nn::{Activation, Mlp};
use metampc_testing::{residual_cartpole, residual_quadrotor};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

fn check_sensitivities(model: &mut dyn Dynamics, x: &[f64], u: &[f64], dt: f64, substeps: usize) {
    let (n, m) = (model.state_dim(), model.input_dim());
    let mut rk4 = Rk4::new(n, m, substeps, 1).unwrap();
    let (mut xn, mut a, mut b) = (vec![0.0; n], vec![0.0; n * n], vec![0.0; n * m]);
    rk4.step_with_sensitivities(model, x, u, dt, &mut xn, &mut a, &mut b).unwrap();
    let mut plain = vec![0.0; n];
    rk4.step(model, x, u, dt, &mut plain).unwrap();
    assert!(xn.iter().zip(&plain).all(|(p, q)| close(*p, *q, 1e-14)));
    let h = 1e-6;
    let mut phi = |xs: &[f64], us: &[f64]| {
        let mut out = vec![0.0; n];
        rk4.step(model, xs, us, dt, &mut out).unwrap();
        out
    };
    for j in 0..n {
        let (mut up, mut down) = (x.to_vec(), x.to_vec());
        up[j] += h;
        down[j] -= h;
        let (pu, pl) = (phi(&up, u), phi(&down, u));
        for i in 0..n {
            let est = (pu[i] - pl[i]) / (2.0 * h);
            assert!(close(a[i * n + j], est, 1e-7), "A[{i},{j}] = {} vs {est} (substeps {substeps})", a[i * n + j]);
        }
    }
    for j in 0..m {
        let (mut up, mut down) = (u.to_vec(), u.to_vec());
        up[j] += h;
        down[j] -= h;
        let (pu, pl) = (phi(x, &up), phi(x, &down));
        for i in 0..n {
            let est = (pu[i] - pl[i]) / (2.0 * h);
            assert!(close(b[i * m + j], est, 1e-7), "B[{i},{j}] = {} vs {est} (substeps {substeps})", b[i * m + j]);
        }
    }
}

#[test]
fn sensitivities_match_finite_differences() {
    let mut rng = Rng::new(3);
    for substeps in [1, 3] {
        let mut cart = CartPole::new(CartPoleParams::default()).unwrap();
        check_sensitivities(&mut cart, &[0.4, -0.3, 0.25, 0.8], &[3.0], 0.05, substeps);
        let mut quad = Quadrotor::new(QuadrotorParams::default()).unwrap();
        check_sensitivities(&mut quad, &[0.1, 0.2, 1.0, -0.1, 0.15, 0.5], &[0.12, 0.15], 0.05, substeps);
        let mut vdp = VanDerPol::new(VanDerPolParams { mu: 0.7, with_input: true }).unwrap();
        check_sensitivities(&mut vdp, &[0.5, 0.5], &[0.2], 0.02, substeps);
        for act in [Activation::Tanh, Activation::Relu] {
            let mlp = Mlp::new(&[8, 64, 64, 64, 3], act, rng.next_u64()).unwrap();
            let mut res = residual_quadrotor(mlp);
            check_sensitivities(&mut res, &[0.1, 0.2, 1.0, -0.1, 0.15, 0.5], &[0.12, 0.15], 0.05, substeps);
            let mlp = Mlp::new(&[5, 64, 64, 64, 2], act, rng.next_u64()).unwrap();
            let mut res = residual_cartpole(mlp);
            check_sensitivities(&mut res, &[0.4, -0.3, 0.25, 0.8], &[3.0], 0.05, substeps);
        }
    }
}

#[test]
fn batched_intervals_match_single_intervals() {
    let mlp = Mlp::new(&[8, 64, 64, 64, 3], Activation::Relu, 11).unwrap();
    let mut model = residual_quadrotor(mlp);
    let mut rng = Rng::new(5);
    let batch = 20;
    let xs: Vec<f64> = (0..batch * 6).map(|_| rng.uniform_in(-0.5, 0.5)).collect();
    let us: Vec<f64> = (0..batch * 2).map(|_| rng.uniform_in(0.08, 0.2)).collect();
    for substeps in [1, 2] {
        let mut rk4 = Rk4::new(6, 2, substeps, batch).unwrap();
        let (mut xn, mut a, mut b) = (vec![0.0; batch * 6], vec![0.0; batch * 36], vec![0.0; batch * 12]);
        rk4.step_batch_with_sensitivities(&mut model, &xs, &us, 0.05, &mut xn, &mut a, &mut b).unwrap();
        for i in 0..batch {
            let (mut x1, mut a1, mut b1) = ([0.0; 6], [0.0; 36], [0.0; 12]);
            rk4.step_with_sensitivities(
                &mut model,
                &xs[i * 6..i * 6 + 6],
                &us[i * 2..i * 2 + 2],
                0.05,
                &mut x1,
                &mut a1,
                &mut b1,
            )
            .unwrap();
            assert!(x1.iter().zip(&xn[i * 6..]).all(|(p, q)| close(*p, *q, 1e-12)));
            assert!(a1.iter().zip(&a[i * 36..]).all(|(p, q)| close(*p, *q, 1e-11)));
            assert!(b1.iter().zip(&b[i * 12..]).all(|(p, q)| close(*p, *q, 1e-11)));
        }
    }
}

/// Harmonic oscillator `x'' = -x` (Van der Pol with mu = 0): the exact flow is a rotation. The
/// global error at t = 2 must fall by ~16x when the step halves.
#[test]
fn rk4_is_fourth_order() {
    let mut model = VanDerPol::new(VanDerPolParams { mu: 0.0, with_input: false }).unwrap();
    let t = 2.0f64;
    let exact = [0.5 * t.cos() + 0.5 * t.sin(), -0.5 * t.sin() + 0.5 * t.cos()];
    let error = |steps: usize, model: &mut VanDerPol| {
        let mut rk4 = Rk4::new(2, 0, 1, 1).unwrap();
        let mut x = vec![0.5, 0.5];
        let mut next = vec![0.0; 2];
        for _ in 0..steps {
            rk4.step(model, &x, &[], t / steps as f64, &mut next).unwrap();
            x.copy_from_slice(&next);
        }
        ((x[0] - exact[0]).powi(2) + (x[1] - exact[1]).powi(2)).sqrt()
    };
    let (e1, e2, e3) = (error(10, &mut model), error(20, &mut model), error(40, &mut model));
    for ratio in [e1 / e2, e2 / e3] {
        assert!((14.0..18.0).contains(&ratio), "error ratios {} {}", e1 / e2, e2 / e3);
    }
    // One interval with 4 substeps equals 4 intervals of one substep.
    let mut four = Rk4::new(2, 0, 4, 1).unwrap();
    let mut one = Rk4::new(2, 0, 1, 1).unwrap();
    let mut a = vec![0.0; 2];
    four.step(&mut model, &[0.5, 0.5], &[], 0.2, &mut a).unwrap();
    let mut b = vec![0.5, 0.5];
    let mut tmp = vec![0.0; 2];
    for _ in 0..4 {
        one.step(&mut model, &b, &[], 0.05, &mut tmp).unwrap();
        b.copy_from_slice(&tmp);
    }
    assert_eq!(a, b);
}

#[test]
fn bad_settings_are_errors() {
    assert!(Rk4::new(2, 0, 0, 1).is_err());
    assert!(Rk4::new(0, 0, 1, 1).is_err());
    let mut rk4 = Rk4::new(4, 1, 1, 2).unwrap();
    let mut cart = CartPole::new(CartPoleParams::default()).unwrap();
    let mut out = vec![0.0; 4];
    assert!(rk4.step(&mut cart, &[0.0; 4], &[0.0], -0.1, &mut out).is_err());
    assert!(rk4.step(&mut cart, &[0.0; 4], &[f64::NAN], 0.1, &mut out).is_err());
    let mut quad = Quadrotor::new(QuadrotorParams::default()).unwrap();
    assert!(rk4.step(&mut quad, &[0.0; 6], &[0.0; 2], 0.1, &mut [0.0; 6]).is_err());
    let mut big = vec![0.0; 12];
    assert!(rk4.step_batch(&mut cart, &[0.0; 12], &[0.0; 3], 0.1, &mut big).is_err(), "over capacity");
}
