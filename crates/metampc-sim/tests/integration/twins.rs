//! The rapier plants against their analytic twins (the paper's equations, RK4 at the physics rate)
//! under an open-loop input that excites the dynamics, for 2 s: they agree within 2e-2 at 250 Hz
//! and the difference halves when the physics step halves (rapier's integrator is first order,
//! RK4's error is negligible beside it): the same systems up to the integrator. The cart-pole's
//! pole falls and swings through more than half a turn; the quadrotor tilts to about -0.4 rad
//! and drifts 1.4 m.

use metampc_dynamics::QuadrotorParams;
use metampc_sim::{AnalyticPlant, CartPoleConfig, Plant, PlantSettings, RapierCartPole, RapierQuadrotor};

fn settings(substeps: usize) -> PlantSettings {
    PlantSettings { substeps, ..PlantSettings::default() }
}

fn cart_force(t: f64) -> f64 {
    3.0 * (2.0 * std::f64::consts::PI * 1.1 * t).sin() + 1.5 * (2.0 * std::f64::consts::PI * 0.37 * t).cos()
}

fn quad_thrust(t: f64, p: &QuadrotorParams) -> [f64; 2] {
    let h = p.hover_thrust();
    let w = 2.0 * std::f64::consts::PI;
    [h * (1.02 + 0.003 * (w * 0.9 * t).sin()), h * (1.02 + 0.003 * (w * 0.9 * t + 0.7).cos())]
}

/// Max abs state difference over a 2 s run.
fn run(plant: &mut dyn Plant, twin: &mut dyn Plant, x0: &[f64], input: &dyn Fn(f64) -> Vec<f64>) -> f64 {
    run_checked(plant, twin, x0, input, &mut |_| {})
}

#[allow(dead_code)]
fn run_checked(
    plant: &mut dyn Plant,
    twin: &mut dyn Plant,
    x0: &[f64],
    input: &dyn Fn(f64) -> Vec<f64>,
    check: &mut dyn FnMut(&dyn Plant),
) -> f64 {
    plant.reset(x0).unwrap();
    twin.reset(x0).unwrap();
    let mut worst = 0.0f64;
    for k in 0..100 {
        let u = input(k as f64 * 0.02);
        assert!(plant.step(&u).unwrap().status.is_running());
        assert!(twin.step(&u).unwrap().status.is_running());
        check(&*plant);
        for (a, b) in plant.state().iter().zip(twin.state()) {
            worst = worst.max((a - b).abs());
        }
    }
    worst
}

#[test]
fn cartpole_matches_its_twin_up_to_the_integrator() {
    let config = CartPoleConfig::default();
    let x0 = [0.0, 0.0, 0.1, 0.0];
    let mut diffs = Vec::new();
    for substeps in [5, 10, 20] {
        let mut plant = RapierCartPole::new(config, settings(substeps)).unwrap();
        let mut twin = AnalyticPlant::cartpole(&config, settings(substeps)).unwrap();
        let mut violation = 0.0f64;
        let mut plant_violation = RapierCartPole::new(config, settings(substeps)).unwrap();
        let d = run(&mut plant, &mut twin, &x0, &|t| vec![cart_force(t)]);
        plant_violation.reset(&x0).unwrap();
        for k in 0..100 {
            plant_violation.step(&[cart_force(k as f64 * 0.02)]).unwrap();
            violation = violation.max(plant_violation.joint_violation());
        }
        println!("cart-pole: joint constraint violation {violation:.2e}");
        assert!(violation < 1e-9, "joint violation {violation:e}");
        println!(
            "cart-pole, {} Hz physics: max state difference {d:.3e}, final {:?} vs {:?}",
            substeps * 50,
            plant.state(),
            twin.state()
        );
        diffs.push(d);
    }
    check_convergence("cart-pole", &diffs);
}

/// Within 2e-2 at 250 Hz, and first order: each halving of the step halves the difference (a
/// ratio of 2 up to the second-order term of the integrator's error).
fn check_convergence(name: &str, diffs: &[f64]) {
    assert!(diffs[0] < 2e-2, "{name}: {:e} at 250 Hz", diffs[0]);
    for pair in diffs.windows(2) {
        let ratio = pair[0] / pair[1];
        assert!(ratio > 1.9, "{name}: the difference shrinks by {ratio:.3} when the step halves ({diffs:?})");
    }
}

#[test]
fn quadrotor_matches_its_twin_up_to_the_integrator() {
    let p = QuadrotorParams::default();
    let x0 = [0.0, 0.0, 1.0, 0.0, 0.05, 0.0];
    let mut diffs = Vec::new();
    for substeps in [5, 10, 20] {
        let mut plant = RapierQuadrotor::new(p, settings(substeps)).unwrap();
        let mut twin = AnalyticPlant::quadrotor(p, settings(substeps)).unwrap();
        let d = run(&mut plant, &mut twin, &x0, &|t| quad_thrust(t, &p).to_vec());
        println!(
            "quadrotor, {} Hz physics: max state difference {d:.3e}, final {:?} vs {:?}",
            substeps * 50,
            plant.state(),
            twin.state()
        );
        diffs.push(d);
    }
    check_convergence("quadrotor", &diffs);
}
