//! The first plan of an episode: `Hold` repeats the measured state, `Rollout` simulates the
//! model (checked against a hand-written RK4 of the same equations), and a rollout that
//! diverges holds its last finite state.

use metampc_dynamics::{CartPole, CartPoleParams, Dynamics, DynamicsError};
use metampc_mpc::{InitialPlan, RtiSettings, RtiSolver};
use metampc_testing::*;

fn with_plan(plan: InitialPlan) -> RtiSettings {
    RtiSettings { initial_plan: plan, ..RtiSettings::default() }
}

#[test]
fn hold_puts_the_measured_state_at_every_stage() {
    assert_eq!(RtiSettings::default().initial_plan, InitialPlan::Hold);
    let mut s = cartpole_solver(with_plan(InitialPlan::Hold));
    let x0 = [0.4, -0.1, 0.15, 0.2];
    s.initialize(&x0, &[25.0]).unwrap();
    for k in 0..=20 {
        assert_eq!(&s.predicted_states()[k * 4..(k + 1) * 4], &x0, "stage {k}");
    }
    // The input guess is clamped to the box of the paper's problem, +-10 N.
    assert!(s.predicted_inputs().iter().all(|&u| u == 10.0));
}

/// Classic RK4 of `f` over `dt`, written out (no shared code with the solver's integrator).
fn rk4(model: &mut CartPole, x: &[f64], u: &[f64], dt: f64) -> Vec<f64> {
    let mut f = |x: &[f64]| {
        let mut out = vec![0.0; 4];
        model.eval(x, u, &mut out).unwrap();
        out
    };
    let add = |x: &[f64], k: &[f64], h: f64| x.iter().zip(k).map(|(a, b)| a + h * b).collect::<Vec<_>>();
    let k1 = f(x);
    let k2 = f(&add(x, &k1, dt / 2.0));
    let k3 = f(&add(x, &k2, dt / 2.0));
    let k4 = f(&add(x, &k3, dt));
    (0..4).map(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])).collect()
}

#[test]
fn rollout_simulates_the_model_under_the_constant_input() {
    let mut s = cartpole_solver(with_plan(InitialPlan::Rollout));
    let x0 = [0.4, -0.1, 0.15, 0.2];
    s.initialize(&x0, &[1.5]).unwrap();
    let mut model = CartPole::new(CartPoleParams::default()).unwrap();
    let mut x = x0.to_vec();
    for k in 1..=20 {
        x = rk4(&mut model, &x, &[1.5], 0.05);
        let plan = &s.predicted_states()[k * 4..(k + 1) * 4];
        for (a, b) in plan.iter().zip(&x) {
            assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "stage {k}: {plan:?} vs {x:?}");
        }
    }
    assert!(s.predicted_inputs().iter().all(|&u| u == 1.5));
}

/// `xdot = 1e8 x`: a model whose rollout overflows within the horizon, as an unadapted
/// learned model's can.
struct Explosive;

impl Dynamics for Explosive {
    fn state_dim(&self) -> usize {
        4
    }
    fn input_dim(&self) -> usize {
        1
    }
    fn eval(&mut self, x: &[f64], _u: &[f64], f: &mut [f64]) -> Result<(), DynamicsError> {
        for (fi, xi) in f.iter_mut().zip(x) {
            *fi = 1e8 * xi;
        }
        Ok(())
    }
    fn eval_with_jacobians(
        &mut self,
        x: &[f64],
        u: &[f64],
        f: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.eval(x, u, f)?;
        a.fill(0.0);
        for i in 0..4 {
            a[i * 4 + i] = 1e8;
        }
        b.fill(0.0);
        Ok(())
    }
}

#[test]
fn a_diverging_rollout_holds_its_last_finite_state() {
    let mut s = RtiSolver::new(cartpole_ocp(), Explosive, with_plan(InitialPlan::Rollout)).unwrap();
    let x0 = [1.0, 0.0, 0.0, 0.0];
    s.initialize(&x0, &[0.0]).unwrap();
    let states = s.predicted_states();
    assert!(states.iter().all(|v| v.is_finite()));
    // Each 0.05 s RK4 step multiplies by about (5e6)^4 / 24 = 2.6e25, so the rollout overflows
    // at the 13th stage: the plan grows until then and repeats its last finite state after.
    let first: Vec<f64> = states.chunks(4).map(|x| x[0]).collect();
    assert!(first[1] > 1e3, "the rollout did run: {first:?}");
    let last_grown = first.windows(2).position(|w| w[1] == w[0]).expect("the plan stops growing");
    assert!(last_grown < 20);
    assert!(first[last_grown..].iter().all(|&v| v == first[last_grown]), "{first:?}");
}

#[test]
fn guess_keeps_the_plan_given_before_the_episode_whatever_the_measured_state() {
    let mut s = cartpole_solver(with_plan(InitialPlan::Guess));
    // At construction the plan is zeros: acados' cart-pole iterate (`x_start = 0`, `u = 0`).
    s.initialize(&[0.4, -0.1, 0.15, 0.2], &[3.0]).unwrap();
    assert!(s.predicted_states().iter().all(|&x| x == 0.0));
    assert!(s.predicted_inputs().iter().all(|&u| u == 0.0));
    let x_start = [0.0, 0.0, 0.75, 0.0];
    let states: Vec<f64> = (0..=20).flat_map(|_| x_start).collect();
    s.set_initial_guess(&states, &[0.0; 20]).unwrap();
    s.initialize(&[0.4, -0.1, 0.15, 0.2], &[3.0]).unwrap();
    assert_eq!(s.predicted_states(), &states[..]);
    assert!(s.predicted_inputs().iter().all(|&u| u == 0.0));
    // The first step linearizes there and still embeds the measured state.
    let mut u = [0.0];
    let report = s.step(&[0.4, -0.1, 0.15, 0.2], &mut u).unwrap();
    assert!(report.status.is_solved(), "{:?}", report.status);
    assert_eq!(&s.predicted_states()[..4], &[0.4, -0.1, 0.15, 0.2]);
}
