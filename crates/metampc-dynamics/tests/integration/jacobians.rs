//! Finite-difference checks of every model's Jacobians, the residual model included.

use metampc_core::Rng;
use metampc_dynamics::{
    CartPole, CartPoleParams, Dynamics, DynamicsError, Quadrotor, QuadrotorParams, ResidualDynamics, VanDerPol,
    VanDerPolParams,
};
use metampc_nn::{Activation, Mlp};
use metampc_testing::{residual_cartpole, residual_quadrotor};
use proptest::prelude::*;

const H: f64 = 1e-6;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

/// Central differences of `f` in every coordinate of `x` and `u` against the analytic Jacobians.
fn check_jacobians(model: &mut dyn Dynamics, x: &[f64], u: &[f64], tol: f64) -> Result<(), String> {
    let (n, m) = (model.state_dim(), model.input_dim());
    let mut f = vec![0.0; n];
    let mut dfdx = vec![0.0; n * n];
    let mut dfdu = vec![0.0; n * m];
    model.eval_with_jacobians(x, u, &mut f, &mut dfdx, &mut dfdu).map_err(|e| e.to_string())?;
    let mut plain = vec![0.0; n];
    model.eval(x, u, &mut plain).map_err(|e| e.to_string())?;
    for i in 0..n {
        if !close(f[i], plain[i], 1e-14) {
            return Err(format!("eval and eval_with_jacobians disagree at row {i}"));
        }
    }
    let mut fd = |xs: &[f64], us: &[f64]| {
        let mut out = vec![0.0; n];
        model.eval(xs, us, &mut out).map(|_| out).map_err(|e| e.to_string())
    };
    for j in 0..n {
        let (mut up, mut down) = (x.to_vec(), x.to_vec());
        up[j] += H;
        down[j] -= H;
        let (fu, fl) = (fd(&up, u)?, fd(&down, u)?);
        for i in 0..n {
            let est = (fu[i] - fl[i]) / (2.0 * H);
            if !close(dfdx[i * n + j], est, tol) {
                return Err(format!("df{i}/dx{j}: analytic {} vs fd {est}", dfdx[i * n + j]));
            }
        }
    }
    for j in 0..m {
        let (mut up, mut down) = (u.to_vec(), u.to_vec());
        up[j] += H;
        down[j] -= H;
        let (fu, fl) = (fd(x, &up)?, fd(x, &down)?);
        for i in 0..n {
            let est = (fu[i] - fl[i]) / (2.0 * H);
            if !close(dfdu[i * m + j], est, tol) {
                return Err(format!("df{i}/du{j}: analytic {} vs fd {est}", dfdu[i * m + j]));
            }
        }
    }
    Ok(())
}

fn vec_in(rng: &mut Rng, lo: &[f64], hi: &[f64]) -> Vec<f64> {
    lo.iter().zip(hi).map(|(&l, &h)| rng.uniform_in(l, h)).collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    #[test]
    fn van_der_pol(seed in any::<u64>(), mu in -1.0f64..2.0, with_input in any::<bool>()) {
        let mut rng = Rng::new(seed);
        let mut model = VanDerPol::new(VanDerPolParams { mu, with_input }).unwrap();
        let x = vec_in(&mut rng, &[-3.0, -3.0], &[3.0, 3.0]);
        let u = if with_input { vec![rng.uniform_in(-1.0, 1.0)] } else { vec![] };
        prop_assert_eq!(check_jacobians(&mut model, &x, &u, 1e-7), Ok(()));
    }

    #[test]
    fn cart_pole(seed in any::<u64>(), ratio in 0.5f64..2.5) {
        let mut rng = Rng::new(seed);
        let mut model = CartPole::new(CartPoleParams::default().scaled(ratio)).unwrap();
        let x = vec_in(&mut rng, &[-2.0, -2.0, -3.2, -5.0], &[2.0, 2.0, 3.2, 5.0]);
        let u = vec![rng.uniform_in(-10.0, 10.0)];
        prop_assert_eq!(check_jacobians(&mut model, &x, &u, 1e-7), Ok(()));
    }

    #[test]
    fn quadrotor(seed in any::<u64>(), mass_ratio in 0.5f64..2.0, inertia_ratio in 0.5f64..2.0) {
        let mut rng = Rng::new(seed);
        let mut model = Quadrotor::new(QuadrotorParams::default().scaled(mass_ratio, inertia_ratio)).unwrap();
        let x = vec_in(&mut rng, &[-1.0, -1.0, 0.0, -1.0, -1.0, -3.0], &[1.0, 1.0, 2.0, 1.0, 1.0, 3.0]);
        let u = vec_in(&mut rng, &[0.05, 0.05], &[0.3, 0.3]);
        prop_assert_eq!(check_jacobians(&mut model, &x, &u, 1e-6), Ok(()));
    }

    #[test]
    fn residual_models_with_an_mlp_inside(seed in any::<u64>(), act in 1usize..4) {
        let activation = [Activation::Relu, Activation::Tanh, Activation::Silu, Activation::Softplus][act];
        let mut rng = Rng::new(seed);
        let mlp = Mlp::new(&[8, 16, 16, 3], activation, seed).unwrap();
        let mut quad = residual_quadrotor(mlp);
        let x = vec_in(&mut rng, &[-1.0, -1.0, 0.0, -1.0, -1.0, -3.0], &[1.0, 1.0, 2.0, 1.0, 1.0, 3.0]);
        let u = vec_in(&mut rng, &[0.05, 0.05], &[0.3, 0.3]);
        prop_assert_eq!(check_jacobians(&mut quad, &x, &u, 1e-6), Ok(()));
        let mlp = Mlp::new(&[5, 16, 16, 2], activation, seed ^ 3).unwrap();
        let mut cart = residual_cartpole(mlp);
        let x = vec_in(&mut rng, &[-2.0, -2.0, -1.0, -3.0], &[2.0, 2.0, 1.0, 3.0]);
        prop_assert_eq!(check_jacobians(&mut cart, &x, &[rng.uniform_in(-10.0, 10.0)], 1e-6), Ok(()));
    }
}

#[test]
fn the_residual_lands_on_the_velocity_rows_only() {
    let nominal = CartPole::new(CartPoleParams::nominal()).unwrap();
    let mlp = Mlp::new(&[5, 8, 2], Activation::Tanh, 1).unwrap();
    let mut nom = nominal.clone();
    let mut res = ResidualDynamics::on_velocity_rows(nominal, mlp.clone()).unwrap();
    let (x, u) = ([0.3, -0.2, 0.1, 0.5], [2.0]);
    let (mut f_nom, mut f_res) = ([0.0; 4], [0.0; 4]);
    nom.eval(&x, &u, &mut f_nom).unwrap();
    res.eval(&x, &u, &mut f_res).unwrap();
    let mut ws = mlp.workspace(1);
    let mut r = [0.0; 2];
    mlp.forward(&mut ws, &[0.3, -0.2, 0.1, 0.5, 2.0], &mut r).unwrap();
    assert_eq!(f_res[0], f_nom[0]);
    assert_eq!(f_res[2], f_nom[2]);
    assert!((f_res[1] - f_nom[1] - r[0]).abs() < 1e-15);
    assert!((f_res[3] - f_nom[3] - r[1]).abs() < 1e-15);
    // Swapping weights is a copy; switching the residual off gives the nominal model.
    let other = Mlp::new(&[5, 8, 2], Activation::Tanh, 2).unwrap();
    res.set_weights(other.params()).unwrap();
    assert_eq!(res.mlp().params(), other.params());
    res.set_residual_enabled(false);
    res.eval(&x, &u, &mut f_res).unwrap();
    assert_eq!(f_res, f_nom);
}

#[test]
fn batches_match_single_points() {
    let mlp = Mlp::new(&[8, 32, 32, 3], Activation::Relu, 5).unwrap();
    let mut model = residual_quadrotor(mlp);
    let mut rng = Rng::new(4);
    let batch = 7;
    let xs: Vec<f64> = (0..batch * 6).map(|_| rng.uniform_in(-1.0, 1.0)).collect();
    let us: Vec<f64> = (0..batch * 2).map(|_| rng.uniform_in(0.05, 0.3)).collect();
    let (mut f, mut a, mut b) = (vec![0.0; batch * 6], vec![0.0; batch * 36], vec![0.0; batch * 12]);
    model.eval_batch_with_jacobians(&xs, &us, &mut f, &mut a, &mut b).unwrap();
    for i in 0..batch {
        let (mut f1, mut a1, mut b1) = ([0.0; 6], [0.0; 36], [0.0; 12]);
        model.eval_with_jacobians(&xs[i * 6..i * 6 + 6], &us[i * 2..i * 2 + 2], &mut f1, &mut a1, &mut b1).unwrap();
        assert!(f1.iter().zip(&f[i * 6..]).all(|(p, q)| close(*p, *q, 1e-12)));
        assert!(a1.iter().zip(&a[i * 36..]).all(|(p, q)| close(*p, *q, 1e-12)));
        assert!(b1.iter().zip(&b[i * 12..]).all(|(p, q)| close(*p, *q, 1e-12)));
    }
}

#[test]
fn bad_parameters_and_shapes_are_errors() {
    assert!(matches!(
        CartPole::new(CartPoleParams { pole_mass: -0.1, ..CartPoleParams::default() }),
        Err(DynamicsError::InvalidSetting(s)) if s.name == "pole_mass"
    ));
    assert!(CartPole::new(CartPoleParams { half_length: 0.0, ..CartPoleParams::default() }).is_err());
    assert!(Quadrotor::new(QuadrotorParams { inertia: f64::NAN, ..QuadrotorParams::default() }).is_err());
    assert!(Quadrotor::new(QuadrotorParams { thrust_min: 1.0, ..QuadrotorParams::default() }).is_err());
    assert!(VanDerPol::new(VanDerPolParams { mu: f64::INFINITY, with_input: false }).is_err());
    let mut cart = CartPole::new(CartPoleParams::default()).unwrap();
    assert!(matches!(cart.eval(&[0.0; 3], &[0.0], &mut [0.0; 4]), Err(DynamicsError::ShapeMismatch(_))));
    let wrong_width = Mlp::<f64>::new(&[4, 8, 2], Activation::Relu, 0).unwrap();
    assert!(ResidualDynamics::on_velocity_rows(cart.clone(), wrong_width).is_err());
    let ok = Mlp::<f64>::new(&[5, 8, 2], Activation::Relu, 0).unwrap();
    assert!(ResidualDynamics::new(cart.clone(), ok.clone(), &[1, 1]).is_err());
    assert!(ResidualDynamics::new(cart, ok, &[1, 4]).is_err());
}
