//! The RTI step on CasADi's generated C (`CompiledModel`) against the same step on the built-in
//! models, along a closed loop: the compiled nominal models compute the same expressions, so the
//! first input and the predicted plan agree to rounding; and a residual network on a compiled
//! nominal model gives the same step as on the built-in one. Needs a C compiler, as the feature.

use std::path::Path;

use metampc::dynamics::{
    CartPole, CartPoleParams, CompileSettings, CompiledModel, CompiledModelSpec, Dynamics, Quadrotor, QuadrotorParams,
    ResidualDynamics, Rk4,
};
use metampc::experiments::ocps;
use metampc::mpc::{RtiSettings, RtiSolver};
use metampc::prelude::*;

fn compiled(file: &str, n: usize, m: usize, rows: Vec<usize>) -> CompiledModel {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let source = root.join("crates/metampc-dynamics/tests/data").join(file);
    let cache = std::env::temp_dir().join(format!("metampc-compiled-step-{}", std::process::id()));
    let spec = CompiledModelSpec::new(n, m, "metampc_f").with_jacobian("metampc_f_jac").with_velocity_rows(rows);
    CompiledModel::from_c_file(&source, &spec, &CompileSettings::new(cache)).unwrap()
}

/// Runs both solvers side by side for `steps` periods on `plant`, each from the state the
/// built-in one's input leads to, and returns the largest difference of first inputs and plans.
fn compare<A: Dynamics, B: Dynamics, P: Dynamics>(
    mut builtin: RtiSolver<A>,
    mut other: RtiSolver<B>,
    plant: &mut P,
    x0: &[f64],
    steps: usize,
) -> (f64, f64) {
    let (n, m) = (plant.state_dim(), plant.input_dim());
    let mut rk4 = Rk4::new(n, m, 5, 1).unwrap();
    let (mut x, mut next) = (x0.to_vec(), vec![0.0; n]);
    let (mut u, mut v) = (vec![0.0; m], vec![0.0; m]);
    let (mut du, mut dplan) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        let a = builtin.step(&x, &mut u).unwrap();
        let b = other.step(&x, &mut v).unwrap();
        assert_eq!(a.status, b.status);
        assert_eq!(a.qp_iterations, b.qp_iterations);
        du = u.iter().zip(&v).map(|(p, q)| (p - q).abs()).fold(du, f64::max);
        let plans = builtin.predicted_states().iter().zip(other.predicted_states());
        dplan = plans.map(|(p, q)| (p - q).abs()).fold(dplan, f64::max);
        rk4.step(plant, &x, &u, 0.02, &mut next).unwrap();
        x.copy_from_slice(&next);
    }
    (du, dplan)
}

#[test]
fn rti_steps_on_the_compiled_cartpole_and_quadrotor_match_the_built_in_steps() {
    let cx0 = [1.2, 0.05, 0.15, -0.05];
    let cart = |model| {
        let mut s = RtiSolver::new(ocps::paper_cartpole().unwrap(), model, RtiSettings::default()).unwrap();
        s.set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
        s.initialize(&cx0, &[0.0]).unwrap();
        s
    };
    let builtin = CartPole::new(CartPoleParams::nominal()).unwrap();
    let mut plant = CartPole::new(CartPoleParams::nominal()).unwrap();
    let (du, dplan) = compare(
        cart(Box::new(builtin) as Box<dyn Dynamics>),
        cart(Box::new(compiled("cartpole_casadi.c", 4, 1, vec![1, 3])) as Box<dyn Dynamics>),
        &mut plant,
        &cx0,
        150,
    );
    assert!(du < 1e-9 && dplan < 1e-9, "cart-pole: inputs differ by {du:e} N, plans by {dplan:e}");

    let params = QuadrotorParams::default();
    let hover = QuadrotorParams::nominal().hover_thrust();
    let qx0 = [0.8, 0.05, 0.6, -0.05, 0.15, 0.0];
    let quad = |model| {
        let mut s = RtiSolver::new(ocps::paper_quadrotor(&params).unwrap(), model, RtiSettings::default()).unwrap();
        s.set_constant_reference(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], &[hover; 2]).unwrap();
        s.initialize(&qx0, &[hover; 2]).unwrap();
        s
    };
    let builtin = Quadrotor::new(QuadrotorParams::nominal()).unwrap();
    let (du, dplan) = compare(
        quad(Box::new(builtin) as Box<dyn Dynamics>),
        quad(Box::new(compiled("quadrotor_casadi.c", 6, 2, vec![1, 3, 5])) as Box<dyn Dynamics>),
        &mut Quadrotor::new(params).unwrap(),
        &qx0,
        150,
    );
    assert!(du < 1e-9 && dplan < 1e-9, "quadrotor: inputs differ by {du:e} N, plans by {dplan:e}");
}

#[test]
fn a_residual_network_on_the_compiled_nominal_model_steps_like_on_the_built_in_one() {
    let mlp = Mlp::<f64>::new(&[5, 16, 16, 2], Activation::Tanh, 3).unwrap();
    let cx0 = [1.2, 0.05, 0.15, -0.05];
    let cart = |model| {
        let mut s = RtiSolver::new(ocps::paper_cartpole().unwrap(), model, RtiSettings::default()).unwrap();
        s.set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
        s.initialize(&cx0, &[0.0]).unwrap();
        s
    };
    let builtin = ResidualDynamics::on_velocity_rows(CartPole::new(CartPoleParams::nominal()).unwrap(), mlp.clone());
    let on_compiled = ResidualDynamics::on_velocity_rows(compiled("cartpole_casadi.c", 4, 1, vec![1, 3]), mlp);
    let (du, dplan) = compare(
        cart(Box::new(builtin.unwrap()) as Box<dyn Dynamics>),
        cart(Box::new(on_compiled.unwrap()) as Box<dyn Dynamics>),
        &mut CartPole::new(CartPoleParams::default()).unwrap(),
        &cx0,
        150,
    );
    assert!(du < 1e-9 && dplan < 1e-9, "residual cart-pole: inputs differ by {du:e} N, plans by {dplan:e}");
}
