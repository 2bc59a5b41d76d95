//! Soak: one simulated hour of cart-pole control with the MetaMLP-style adapter updating at
//! every control step (180 000 updates), checking that no value ever becomes non-finite and
//! that memory stays flat. Ignored by default (about ten minutes):
//! `cargo test --release --test integration soak -- --ignored --nocapture`.

use metampc::adapt::{AdapterConfig, UpdateMode, UpdateSchedule, Variant};
use metampc::experiments::closed_loop::{ControllerSpec, build_controller};
use metampc::experiments::systems::{CartPoleRobot, Robot};
use metampc::mpc::RtiSettings;
use metampc::sim::PlantSettings;
use metampc::sim::tasks::Trial;

/// Resident memory in kB (Linux), from /proc/self/statm.
fn rss_kb() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: u64 = statm.split_whitespace().nth(1).and_then(|v| v.parse().ok()).unwrap_or(0);
    pages * 4
}

#[test]
#[ignore]
fn one_hour_of_control_with_an_update_every_step() {
    let robot = CartPoleRobot;
    let adapter =
        AdapterConfig { schedule: UpdateSchedule::EveryStep, mode: UpdateMode::Inline, ..AdapterConfig::default() };
    let spec = ControllerSpec {
        variant: Variant::Mlp,
        meta_init: None,
        network_seed: 1,
        adapter,
        rti: RtiSettings::default(),
        scale_stage_costs: false,
        gravity: metampc::dynamics::GRAVITY,
    };
    let mut controller = build_controller(&robot, &spec, 0.02).unwrap();
    let settings = PlantSettings { noise_std: vec![1e-3; 4], noise_seed: 2, ..PlantSettings::default() };
    let mut plant = robot.plant(&robot.true_params(), settings).unwrap();
    let (mut y, mut u) = (vec![0.0; 4], vec![0.0; 1]);
    let steps_per_episode = 500;
    let episodes = 3600 * 50 / steps_per_episode;
    let mut rss = Vec::new();
    let mut updates = 0u64;
    for e in 0..episodes {
        let x0 = Trial::new(e as u64 + 1).initial_state(&robot.initial_states());
        plant.reset(&x0).unwrap();
        plant.measure(&mut y).unwrap();
        controller.start_episode(&y, &[0.0]).unwrap();
        for _ in 0..steps_per_episode {
            let report = controller.step(&y, &mut u).unwrap();
            assert!(u.iter().all(|v| v.is_finite()), "non-finite input");
            assert!(controller.solver().predicted_states().iter().all(|v| v.is_finite()));
            updates += u64::from(report.adaptation.update.is_some());
            let out = plant.step(&u).unwrap();
            if !out.status.is_running() {
                break;
            }
            plant.measure(&mut y).unwrap();
        }
        assert!(controller.solver().dynamics().mlp().params().iter().all(|v| v.is_finite()), "non-finite weights");
        if e % 36 == 35 {
            rss.push(rss_kb());
            println!(
                "{:>5.1} min simulated, {updates} updates, rss {} kB",
                (e + 1) as f64 * 10.0 / 60.0,
                rss.last().unwrap()
            );
        }
    }
    let (first, last) = (rss[1], *rss.last().unwrap());
    assert!(last <= first + 2048, "memory grew from {first} kB to {last} kB");
    assert!(updates > 150_000, "{updates} updates");
}
