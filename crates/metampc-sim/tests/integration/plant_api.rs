//! The plant interface: zero-order hold at the control rate, saturation, seeded noise,
//! reproducibility, episode endings, and bad input.

use metampc_dynamics::{CartPoleParams, QuadrotorParams};
use metampc_sim::{
    AnalyticPlant, CartPoleConfig, EpisodeStatus, Plant, PlantSettings, RapierCartPole, RapierQuadrotor, SimError,
};

fn noisy(seed: u64) -> PlantSettings {
    PlantSettings { noise_std: vec![0.01, 0.02, 0.01, 0.02], noise_seed: seed, ..PlantSettings::default() }
}

fn episode(plant: &mut dyn Plant) -> Vec<u64> {
    plant.reset(&[0.2, 0.0, 0.1, 0.0]).unwrap();
    let mut bits = Vec::new();
    let mut y = vec![0.0; plant.state_dim()];
    for k in 0..200 {
        plant.step(&[(k as f64 * 0.1).sin() * 4.0]).unwrap();
        plant.measure(&mut y).unwrap();
        bits.extend(y.iter().chain(plant.state()).map(|v| v.to_bits()));
    }
    bits
}

#[test]
fn the_same_seed_gives_bitwise_identical_runs() {
    let config = CartPoleConfig::default();
    let a = episode(&mut RapierCartPole::new(config, noisy(7)).unwrap());
    let b = episode(&mut RapierCartPole::new(config, noisy(7)).unwrap());
    let c = episode(&mut RapierCartPole::new(config, noisy(8)).unwrap());
    assert_eq!(a, b);
    assert_ne!(a, c);
    let twin = |seed| AnalyticPlant::cartpole(&config, noisy(seed)).unwrap();
    assert_eq!(episode(&mut twin(3)), episode(&mut twin(3)));
}

#[test]
fn noise_has_the_requested_standard_deviation() {
    let mut plant = AnalyticPlant::van_der_pol(
        0.2,
        PlantSettings { noise_std: vec![0.025, 0.05], noise_seed: 1, ..PlantSettings::default() },
    )
    .unwrap();
    plant.reset(&[0.5, 0.5]).unwrap();
    let (mut s0, mut s1) = (0.0, 0.0);
    let mut y = [0.0; 2];
    let n = 20_000;
    for _ in 0..n {
        plant.measure(&mut y).unwrap();
        s0 += (y[0] - 0.5).powi(2);
        s1 += (y[1] - 0.5).powi(2);
    }
    let (sd0, sd1) = ((s0 / n as f64).sqrt(), (s1 / n as f64).sqrt());
    assert!((sd0 - 0.025).abs() < 0.001 && (sd1 - 0.05).abs() < 0.002, "{sd0} {sd1}");
}

#[test]
fn time_and_zero_order_hold() {
    let mut plant = RapierQuadrotor::new(QuadrotorParams::default(), PlantSettings::default()).unwrap();
    assert_eq!(plant.settings().physics_rate(), 250.0);
    plant.reset(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
    for _ in 0..50 {
        plant.step(&[0.13, 0.13]).unwrap();
    }
    assert!((plant.time() - 1.0).abs() < 1e-12);
    plant.reset(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(plant.time(), 0.0);
}

#[test]
fn inputs_are_saturated_and_reported() {
    let p = QuadrotorParams::default();
    let mut plant = RapierQuadrotor::new(p, PlantSettings::default()).unwrap();
    plant.reset(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
    assert!(plant.step(&[1.0, 0.1]).unwrap().saturated);
    // Saturated to [thrust_max, 0.1]: the same as asking for it.
    let mut other = RapierQuadrotor::new(p, PlantSettings::default()).unwrap();
    other.reset(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
    assert!(!other.step(&[p.thrust_max, 0.1]).unwrap().saturated);
    assert_eq!(plant.state(), other.state());
    let mut cart = RapierCartPole::new(CartPoleConfig::default(), PlantSettings::default()).unwrap();
    assert!(cart.step(&[-50.0]).unwrap().saturated);
    assert_eq!(cart.input_bounds(), (&[-10.0][..], &[10.0][..]));
}

#[test]
fn a_blown_up_state_ends_the_episode_with_a_status() {
    let settings = PlantSettings {
        state_lower: vec![-1.0, -10.0, -10.0, -10.0],
        state_upper: vec![1.0, 10.0, 10.0, 10.0],
        ..PlantSettings::default()
    };
    let mut cart = RapierCartPole::new(CartPoleConfig::default(), settings).unwrap();
    cart.reset(&[0.0; 4]).unwrap();
    let mut status = EpisodeStatus::Running;
    for _ in 0..200 {
        status = cart.step(&[10.0]).unwrap().status;
        if !status.is_running() {
            break;
        }
    }
    assert!(matches!(status, EpisodeStatus::OutOfBounds { component: 0, .. }), "{status:?}");
    assert!(matches!(cart.step(&[0.0]), Err(SimError::EpisodeOver(_))));
    cart.reset(&[0.0; 4]).unwrap();
    assert!(cart.step(&[0.0]).unwrap().status.is_running());
    // A model that diverges to infinity: the Van der Pol with huge damping from a large state.
    let mut vdp = AnalyticPlant::van_der_pol(1e3, PlantSettings::default()).unwrap();
    vdp.reset(&[50.0, 50.0]).unwrap();
    let mut ended = false;
    for _ in 0..100 {
        if !vdp.step(&[]).unwrap().status.is_running() {
            ended = true;
            break;
        }
    }
    assert!(ended);
    assert!(matches!(vdp.status(), EpisodeStatus::NonFinite { .. }));
}

#[test]
fn bad_input_is_an_error() {
    let mut cart = RapierCartPole::new(CartPoleConfig::default(), PlantSettings::default()).unwrap();
    assert!(matches!(cart.step(&[f64::NAN]), Err(SimError::NonFinite(_))));
    assert!(matches!(cart.step(&[1.0, 2.0]), Err(SimError::ShapeMismatch(_))));
    assert!(matches!(cart.reset(&[0.0; 3]), Err(SimError::ShapeMismatch(_))));
    assert!(matches!(cart.reset(&[0.0, f64::INFINITY, 0.0, 0.0]), Err(SimError::NonFinite(_))));
    let mut y = [0.0; 3];
    assert!(cart.measure(&mut y).is_err());
    let bad_mass = CartPoleConfig {
        params: CartPoleParams { pole_mass: -0.1, ..CartPoleParams::default() },
        ..CartPoleConfig::default()
    };
    assert!(RapierCartPole::new(bad_mass, PlantSettings::default()).is_err());
    let bad_length = CartPoleConfig {
        params: CartPoleParams { half_length: -0.5, ..CartPoleParams::default() },
        ..CartPoleConfig::default()
    };
    assert!(RapierCartPole::new(bad_length, PlantSettings::default()).is_err());
    assert!(
        RapierQuadrotor::new(QuadrotorParams { mass: 0.0, ..QuadrotorParams::default() }, PlantSettings::default())
            .is_err()
    );
    assert!(
        RapierQuadrotor::new(QuadrotorParams::default(), PlantSettings { substeps: 0, ..PlantSettings::default() })
            .is_err()
    );
    assert!(
        RapierQuadrotor::new(
            QuadrotorParams::default(),
            PlantSettings { noise_std: vec![0.1; 3], ..PlantSettings::default() }
        )
        .is_err()
    );
    let mut quad = RapierQuadrotor::new(QuadrotorParams::default(), PlantSettings::default()).unwrap();
    assert!(quad.step(&[0.1, f64::NEG_INFINITY]).is_err());
}

/// An episode after a reset is bitwise the same whatever ran before it (the gymnasium
/// determinism contract, and what makes data collection independent of episode order).
#[test]
fn reset_forgets_the_previous_episode_to_the_bit() {
    type Case = (Box<dyn Plant>, Vec<f64>, Vec<f64>);
    let plants: Vec<Case> = vec![
        (
            Box::new(RapierCartPole::new(CartPoleConfig::default(), PlantSettings::default()).unwrap()),
            vec![0.7123, 0.0131, 0.1377, -0.0291],
            vec![3.0],
        ),
        (
            Box::new(RapierQuadrotor::new(QuadrotorParams::default(), PlantSettings::default()).unwrap()),
            vec![0.31, -0.02, 0.87, 0.05, 0.113, -0.04],
            vec![0.15, 0.13],
        ),
    ];
    for (mut plant, x0, u) in plants {
        let run = |plant: &mut Box<dyn Plant>| {
            plant.reset(&x0).unwrap();
            let mut trace = Vec::new();
            for _ in 0..20 {
                plant.step(&u).unwrap();
                trace.extend_from_slice(plant.state());
            }
            trace
        };
        let first = run(&mut plant);
        // A different history in between.
        let other: Vec<f64> = x0.iter().map(|v| v * 0.37 + 0.01).collect();
        plant.reset(&other).unwrap();
        for _ in 0..37 {
            plant.step(&u.iter().map(|v| v * 0.5).collect::<Vec<_>>()).unwrap();
        }
        let second = run(&mut plant);
        let bits = |t: &[f64]| t.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&first), bits(&second));
    }
}
