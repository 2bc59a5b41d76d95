//! Physical checks of the rapier plants: energy conservation of the unforced cart-pole, hover
//! equilibrium and the torque of a thrust difference for the quadrotor.

use metampc_dynamics::{CartPoleParams, QuadrotorParams};
use metampc_sim::{CartPoleConfig, Plant, PlantSettings, RapierCartPole, RapierQuadrotor, cartpole_energy};

/// Energy error of the unforced, frictionless cart-pole over 10 s, relative to the initial
/// energy: `(drift, excursion)`, where the drift is the change of the energy level (mean over the
/// last second minus mean over the first) and the excursion the largest instantaneous error.
fn energy_error(substeps: usize) -> (f64, f64) {
    let config = CartPoleConfig::default();
    let mut plant = RapierCartPole::new(config, PlantSettings { substeps, ..PlantSettings::default() }).unwrap();
    // The pole starts 0.5 rad from upright with the cart moving: it falls, swings through the
    // bottom at about 9 rad/s and back up near the top, again and again (the demanding case).
    let x0 = [0.0, 0.3, 0.5, 0.0];
    plant.reset(&x0).unwrap();
    let e0 = cartpole_energy(&config.params, &x0);
    let energies: Vec<f64> = (0..500)
        .map(|_| {
            plant.step(&[0.0]).unwrap();
            cartpole_energy(&config.params, plant.state())
        })
        .collect();
    let mean = |w: &[f64]| w.iter().sum::<f64>() / w.len() as f64;
    let drift = (mean(&energies[450..]) - mean(&energies[..50])).abs() / e0;
    let excursion = energies.iter().map(|e| (e - e0).abs()).fold(0.0, f64::max) / e0;
    (drift, excursion)
}

#[test]
fn unforced_cartpole_energy_drifts_less_than_one_percent_and_less_at_finer_steps() {
    let errors: Vec<(f64, f64)> = [5, 10, 20].iter().map(|&s| energy_error(s)).collect();
    println!("energy over 10 s at 250/500/1000 Hz, (drift, largest excursion) relative to E0: {errors:?}");
    let (drift, excursion): (Vec<f64>, Vec<f64>) = errors.into_iter().unzip();
    assert!(drift[0] < 0.01, "drift {:e} at 250 Hz", drift[0]);
    assert!(drift[1] < drift[0] && drift[2] < drift[1], "drift {drift:?}");
    // The instantaneous error of the first-order integrator oscillates without growing, and
    // halves with the step.
    assert!(excursion[1] < 0.55 * excursion[0] && excursion[2] < 0.55 * excursion[1], "excursion {excursion:?}");
}

#[test]
fn quadrotor_hovers_at_rest_with_equal_thrusts() {
    let p = QuadrotorParams::default();
    let mut plant = RapierQuadrotor::new(p, PlantSettings::default()).unwrap();
    let x0 = [0.3, 0.0, 1.0, 0.0, 0.0, 0.0];
    plant.reset(&x0).unwrap();
    let hover = p.hover_thrust();
    let mut worst = 0.0f64;
    for _ in 0..100 {
        let out = plant.step(&[hover, hover]).unwrap();
        assert!(!out.saturated);
        worst = plant.state().iter().zip(&x0).fold(worst, |w, (a, b)| w.max((a - b).abs()));
    }
    assert!(worst < 1e-9, "drift {worst:e} in 2 s of hover");
}

#[test]
fn a_thrust_difference_gives_the_expected_angular_acceleration() {
    let p = QuadrotorParams::default();
    let mut plant = RapierQuadrotor::new(p, PlantSettings::default()).unwrap();
    plant.reset(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
    let (t1, t2) = (0.12, 0.15);
    plant.step(&[t1, t2]).unwrap();
    let expected = (t2 - t1) * p.arm_length / (std::f64::consts::SQRT_2 * p.inertia);
    let measured = plant.state()[5] / 0.02;
    assert!((measured - expected).abs() <= 1e-9 * expected, "{measured} vs {expected}");
    // And the total thrust accelerates the body along its up axis.
    let zdd = plant.state()[3] / 0.02;
    assert!(((zdd - ((t1 + t2) / p.mass - p.gravity)) / zdd).abs() < 1e-3, "vertical acceleration {zdd}");
}

#[test]
fn cart_friction_and_pole_damping_dissipate_energy() {
    let params = CartPoleParams::default();
    let config = CartPoleConfig { cart_friction: 0.5, pole_damping: 0.05, ..CartPoleConfig::default() };
    let mut plant = RapierCartPole::new(config, PlantSettings::default()).unwrap();
    let x0 = [0.0, 1.0, 3.0, 0.0];
    plant.reset(&x0).unwrap();
    let e0 = cartpole_energy(&params, &x0);
    for _ in 0..500 {
        plant.step(&[0.0]).unwrap();
    }
    let e1 = cartpole_energy(&params, plant.state());
    assert!(e1 < e0 - 0.1, "energy {e0} -> {e1}");
}
