//! Closed loop with the nominal model equal to the true dynamics (plant: RK4 at 250 Hz, inputs
//! held over the 20 ms control period): the cart-pole is stabilized from the paper's initial-state
//! distribution in 100 of 100 seeded trials; the quadrotor is stabilized at [0, 0, 1, 0, 0, 0]
//! and tracks the paper's circle with a mean position error below 2 cm after the first period.

use metampc_core::Rng;
use metampc_dynamics::{CartPole, CartPoleParams, Quadrotor, QuadrotorParams};
use metampc_mpc::RtiSettings;
use metampc_testing::*;

const PERIOD: f64 = 0.02;

#[test]
fn cartpole_is_stabilized_in_100_of_100_trials() {
    let mut times = Vec::new();
    for seed in 1..=100u64 {
        let mut rng = Rng::new(seed);
        let x0 = [
            rng.uniform_in(-2.0, 2.0),
            rng.uniform_in(-0.1, 0.1),
            rng.uniform_in(-0.2, 0.2),
            rng.uniform_in(-0.1, 0.1),
        ];
        let mut solver = cartpole_solver(RtiSettings::default());
        solver.initialize(&x0, &[0.0]).unwrap();
        let mut plant = Simulator::new(CartPole::new(CartPoleParams::default()).unwrap(), &x0);
        let mut u = [0.0];
        let mut stabilized = None;
        for step in 0..500 {
            let report = solver.step(&plant.x, &mut u).unwrap();
            assert!(report.status.is_solved(), "seed {seed} step {step}: {report:?}");
            plant.step(&u, PERIOD);
            let norm = plant.x.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm < 0.05 && stabilized.is_none() {
                stabilized = Some((step + 1) as f64 * PERIOD);
            }
        }
        let t = stabilized.unwrap_or_else(|| panic!("seed {seed} from {x0:?} not stabilized; final {:?}", plant.x));
        let final_norm = plant.x.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(final_norm < 0.05, "seed {seed}: left the 0.05 ball ({final_norm})");
        times.push(t);
    }
    let mean = times.iter().sum::<f64>() / times.len() as f64;
    println!(
        "cart-pole: 100/100 stabilized, mean time {mean:.2} s, max {:.2} s",
        times.iter().cloned().fold(0.0, f64::max)
    );
}

#[test]
fn quadrotor_is_stabilized_at_the_hover_point() {
    let params = QuadrotorParams::default();
    for seed in 1..=10u64 {
        let mut rng = Rng::new(seed);
        let v = |rng: &mut Rng| rng.uniform_in(-0.1, 0.1);
        let x0 = [
            rng.uniform_in(-1.0, 1.0),
            v(&mut rng),
            rng.uniform_in(0.5, 1.5),
            v(&mut rng),
            rng.uniform_in(-0.2, 0.2),
            v(&mut rng),
        ];
        let mut solver = quadrotor_solver(RtiSettings::default());
        let hover = params.hover_thrust();
        solver.initialize(&x0, &[hover, hover]).unwrap();
        let mut plant = Simulator::new(Quadrotor::new(params).unwrap(), &x0);
        let mut u = [0.0; 2];
        for step in 0..500 {
            let report = solver.step(&plant.x, &mut u).unwrap();
            assert!(report.status.is_solved(), "seed {seed} step {step}: {report:?}");
            assert!(u.iter().all(|&t| (params.thrust_min..=params.thrust_max).contains(&t)));
            plant.step(&u, PERIOD);
        }
        let target = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        let err = plant.x.iter().zip(&target).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(err < 1e-3, "seed {seed}: state error {err:e} after 10 s: {:?}", plant.x);
    }
}

/// The circle of docs/protocol.md (experiments): centre (0, 1), radius 0.5 m, period 15 s; position and velocity
/// on the circle, angles zero.
fn circle(t: f64) -> [f64; 6] {
    let w = 2.0 * std::f64::consts::PI / 15.0;
    let (s, c) = (w * t).sin_cos();
    [0.5 * c, -0.5 * w * s, 1.0 + 0.5 * s, 0.5 * w * c, 0.0, 0.0]
}

#[test]
fn quadrotor_tracks_the_circle() {
    let params = QuadrotorParams::default();
    let hover = params.hover_thrust();
    let horizon = 20;
    let mut solver = quadrotor_solver(RtiSettings::default());
    let x0 = circle(0.0);
    solver.initialize(&x0, &[hover, hover]).unwrap();
    let mut plant = Simulator::new(Quadrotor::new(params).unwrap(), &x0);
    let mut u = [0.0; 2];
    let mut reference = vec![0.0; (horizon + 1) * 6];
    let steps_per_period = (15.0 / PERIOD) as usize;
    let mut errors = Vec::new();
    for step in 0..2 * steps_per_period {
        let t = step as f64 * PERIOD;
        for k in 0..=horizon {
            reference[k * 6..(k + 1) * 6].copy_from_slice(&circle(t + k as f64 * 0.05));
        }
        solver.set_state_reference(&reference).unwrap();
        let report = solver.step(&plant.x, &mut u).unwrap();
        assert!(report.status.is_solved(), "step {step}: {report:?}");
        plant.step(&u, PERIOD);
        if step >= steps_per_period {
            let r = circle(t + PERIOD);
            errors.push(((plant.x[0] - r[0]).powi(2) + (plant.x[2] - r[2]).powi(2)).sqrt());
        }
    }
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    println!("quadrotor circle: mean x-z error over the second period {:.4} m", mean);
    assert!(mean < 0.02, "mean tracking error {mean} m");
}
