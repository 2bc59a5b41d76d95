//! The adapter: labels against the analytic accelerations on a noiseless plant, guards on
//! poisoned batches, persistence of the optimizer, and a background mode that never blocks.

use metampc_adapt::{Adapter, AdapterConfig, LabelPairing, Labeler, UpdateMode, UpdateOutcome, UpdateSchedule};
use metampc_dynamics::{CartPole, CartPoleParams, Dynamics};
use metampc_nn::{Activation, AdamConfig, Mlp};
use metampc_sim::{AnalyticPlant, CartPoleConfig, Plant, PlantSettings};

/// Labels on a noiseless plant are the true minus the nominal acceleration, up to the
/// backward difference's O(dt) error: it halves when the control period halves.
#[test]
fn labels_are_the_acceleration_residual_of_a_noiseless_plant() {
    let mut errors = Vec::new();
    for rate in [50.0, 100.0, 200.0] {
        let config = CartPoleConfig::default();
        let mut plant = AnalyticPlant::cartpole(
            &config,
            PlantSettings { control_rate: rate, substeps: 10, ..PlantSettings::default() },
        )
        .unwrap();
        let nominal = CartPole::new(CartPoleParams::nominal()).unwrap();
        let mut truth = CartPole::new(CartPoleParams::default()).unwrap();
        let mut labeler = Labeler::new(nominal.clone(), &[1, 3], 1.0 / rate).unwrap();
        let mut nom = nominal;
        plant.reset(&[0.0, 0.2, 0.1, -0.1]).unwrap();
        let mut worst = 0.0f64;
        let steps = (0.5 * rate) as usize;
        for k in 0..steps {
            let u = [2.0 * (k as f64 / rate * 5.0).sin()];
            let x = plant.state().to_vec();
            plant.step(&u).unwrap();
            let mut label = [0.0; 2];
            labeler.label(&x, &u, plant.state(), &mut label).unwrap();
            let (mut ft, mut fn_) = ([0.0; 4], [0.0; 4]);
            truth.eval(&x, &u, &mut ft).unwrap();
            nom.eval(&x, &u, &mut fn_).unwrap();
            worst = worst.max((label[0] - (ft[1] - fn_[1])).abs()).max((label[1] - (ft[3] - fn_[3])).abs());
        }
        errors.push(worst);
    }
    println!("label errors at 50/100/200 Hz: {errors:?}");
    assert!(errors[0] < 0.5, "{errors:?}");
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        assert!((1.8..2.2).contains(&ratio), "the error should halve with dt: {errors:?}");
    }
}

fn adapter(mode: UpdateMode, epochs: usize, lr: f64) -> Adapter<CartPole> {
    let mlp = Mlp::new(&[5, 32, 32, 2], Activation::Relu, 3).unwrap();
    let config = AdapterConfig {
        schedule: UpdateSchedule::EveryStep,
        epochs,
        batch_size: 10,
        buffer_capacity: 50,
        optimizer: AdamConfig::with_lr(lr),
        mode,
        ..AdapterConfig::default()
    };
    Adapter::new(CartPole::new(CartPoleParams::nominal()).unwrap(), &[1, 3], &mlp, config, 0.02).unwrap()
}

/// Feeds `steps` observations of a smooth trajectory.
fn feed(a: &mut Adapter<CartPole>, steps: usize, start: usize) -> Vec<metampc_adapt::AdaptationEvent> {
    (start..start + steps)
        .map(|k| {
            let t = k as f64 * 0.02;
            a.observe(&[t.sin(), t.cos(), 0.1 * t.sin(), 0.1 * t.cos()], &[t.cos()]).unwrap()
        })
        .collect()
}

#[test]
fn updates_start_once_k_samples_exist_and_keep_the_optimizer_state() {
    let mut a = adapter(UpdateMode::Inline, 5, 1e-3);
    let events = feed(&mut a, 30, 0);
    // Sample k needs observation k + 1, so the 10th sample exists at the 11th observation.
    assert!(events[..10].iter().all(|e| e.update.is_none()));
    assert!(events[10..].iter().all(|e| e.update.map(|u| u.outcome) == Some(UpdateOutcome::Accepted)));
    let losses: Vec<f64> = events[10..].iter().map(|e| e.update.unwrap().loss_before).collect();
    assert!(losses.last().unwrap() < &losses[0], "fine-tuning should reduce the loss: {losses:?}");
    assert_eq!(a.stats().accepted, 20);
    let (report, weights) = a.poll().unwrap();
    assert!(report.is_none(), "inline updates are reported by observe");
    assert!(weights.is_some());
    assert!(a.poll().unwrap().1.is_none(), "weights are handed over once");
}

#[test]
fn a_poisoned_batch_is_discarded_and_the_last_good_weights_kept() {
    let mut a = adapter(UpdateMode::Inline, 5, 1e-3);
    feed(&mut a, 15, 0);
    let good = a.poll().unwrap().1.unwrap().to_vec();
    // A measurement with an absurd velocity: its label squares to infinity in the loss.
    let event = a.observe(&[0.0, 1e200, 0.0, 0.0], &[0.0]).unwrap();
    let report = event.update.unwrap();
    assert_eq!(report.outcome, UpdateOutcome::RejectedNonFinite, "{report:?}");
    assert!(a.poll().unwrap().1.is_none(), "no weights from a rejected update");
    assert_eq!(a.stats().rejected_non_finite, 1);
    // The next update (the poisoned sample is still in the batch) is rejected too, and the
    // weights handed over afterwards continue from the last good ones.
    let event = a.observe(&[0.1, 0.9, 0.0, 0.1], &[0.0]).unwrap();
    assert_eq!(event.update.unwrap().outcome, UpdateOutcome::RejectedNonFinite);
    feed(&mut a, 12, 100);
    let after = a.poll().unwrap().1.unwrap().to_vec();
    assert!(after.iter().all(|v| v.is_finite()));
    assert_ne!(after, good);
}

#[test]
fn an_update_that_makes_its_loss_worse_is_discarded_with_its_optimizer_steps() {
    // A learning rate of 5 makes Adam overshoot wildly.
    let mut wild = adapter(UpdateMode::Inline, 20, 5.0);
    let events = feed(&mut wild, 12, 0);
    let report = events.iter().find_map(|e| e.update).unwrap();
    assert_eq!(report.outcome, UpdateOutcome::RejectedWorse, "{report:?}");
    assert!(report.loss_after > 2.0 * report.loss_before);
    assert!(wild.poll().unwrap().1.is_none());
    assert!(wild.stats().rejected_worse >= 1);
}

#[test]
fn background_updates_never_block_the_control_step() {
    // An update of 200000 Adam steps on a 32-wide network (about a second) takes far longer than
    // the 500 control steps below (about a millisecond), which must finish while the worker is
    // still busy: had any of them waited for the worker, it would have seen the update finish.
    let mut a = adapter(UpdateMode::Background, 200_000, 1e-4);
    let events = feed(&mut a, 11, 0);
    assert!(events[10].update_started, "the first update starts once K samples exist");
    let mut reports = 0;
    for k in 0..500 {
        let t = (11 + k) as f64 * 0.02;
        let e = a.observe(&[t.sin(), t.cos(), 0.0, 0.0], &[0.0]).unwrap();
        assert!(!e.update_started, "no second update while the first runs");
        let (report, _) = a.poll().unwrap();
        reports += usize::from(report.is_some());
    }
    assert_eq!(reports, 0, "the loop ran to completion while the worker was busy");
    assert!(a.stats().skipped_busy >= 499, "{:?}", a.stats());
    a.wait_idle().unwrap();
    let (report, weights) = a.poll().unwrap();
    assert_eq!(report.map(|r| r.outcome), Some(UpdateOutcome::Accepted));
    assert!(weights.is_some());
}

#[test]
fn background_and_inline_compute_the_same_update() {
    let mut inline = adapter(UpdateMode::Inline, 5, 1e-3);
    let mut background = adapter(UpdateMode::Background, 5, 1e-3);
    let a = feed(&mut inline, 11, 0);
    feed(&mut background, 11, 0);
    background.wait_idle().unwrap();
    let (report, weights) = background.poll().unwrap();
    assert_eq!(report.unwrap().loss_after, a[10].update.unwrap().loss_after);
    assert_eq!(weights.unwrap(), inline.poll().unwrap().1.unwrap());
}

#[test]
fn bad_settings_and_input_are_errors() {
    let mlp = Mlp::new(&[5, 8, 2], Activation::Relu, 0).unwrap();
    let nominal = CartPole::new(CartPoleParams::nominal()).unwrap();
    let bad = |config: AdapterConfig| Adapter::new(nominal.clone(), &[1, 3], &mlp, config, 0.02).is_err();
    assert!(bad(AdapterConfig { batch_size: 0, ..AdapterConfig::default() }));
    assert!(bad(AdapterConfig { buffer_capacity: 5, ..AdapterConfig::default() }));
    assert!(bad(AdapterConfig { schedule: UpdateSchedule::Period(-1.0), ..AdapterConfig::default() }));
    assert!(bad(AdapterConfig { max_loss_ratio: 0.5, ..AdapterConfig::default() }));
    assert!(Adapter::new(nominal.clone(), &[1], &mlp, AdapterConfig::default(), 0.02).is_err(), "rows vs outputs");
    let mut a = Adapter::new(nominal, &[1, 3], &mlp, AdapterConfig::default(), 0.02).unwrap();
    assert!(a.observe(&[0.0, f64::NAN, 0.0, 0.0], &[0.0]).is_err());
    assert!(a.observe(&[0.0; 3], &[0.0]).is_err());
}

/// The control steps (from 0) at which a periodic adapter of `T = 0.5 s`, `K = 32` at 50 Hz
/// updates over `steps` steps of one episode.
fn update_steps(aligned: bool, steps: usize) -> Vec<usize> {
    let mlp = Mlp::new(&[5, 16, 2], Activation::Relu, 1).unwrap();
    let config = AdapterConfig {
        schedule: UpdateSchedule::Period(0.5),
        epochs: 1,
        batch_size: 32,
        buffer_capacity: 320,
        aligned_to_period: aligned,
        ..AdapterConfig::default()
    };
    let mut a = Adapter::new(CartPole::new(CartPoleParams::nominal()).unwrap(), &[1, 3], &mlp, config, 0.02).unwrap();
    a.start_episode();
    (0..steps)
        .filter(|&k| {
            let t = k as f64 * 0.02;
            a.observe(&[0.1 * t.sin(), 0.1 * t.cos(), 0.05 * t, 0.05], &[t.cos()]).unwrap().update.is_some()
        })
        .collect()
}

#[test]
fn periodic_updates_start_once_a_batch_exists_or_on_the_period_grid() {
    // The 32nd sample is labelled at step 32 (samples start at step 1); a period is 25 steps.
    assert_eq!(update_steps(false, 110), vec![32, 57, 82, 107]);
    // The authors' rule: steps 0, 25, 50, ... once 32 samples exist, so the first is at 1.0 s.
    assert_eq!(update_steps(true, 110), vec![50, 75, 100]);
}

#[test]
fn updates_that_keep_their_best_iterate_never_end_worse() {
    let mlp = Mlp::new(&[5, 16, 2], Activation::Relu, 2).unwrap();
    let config = AdapterConfig {
        schedule: UpdateSchedule::EveryStep,
        epochs: 20,
        batch_size: 10,
        buffer_capacity: 50,
        // A learning rate large enough that plain Adam overshoots these small batches.
        optimizer: AdamConfig::with_lr(0.05),
        keep_best_iterate: true,
        max_loss_ratio: f64::INFINITY,
        ..AdapterConfig::default()
    };
    let mut a = Adapter::new(CartPole::new(CartPoleParams::nominal()).unwrap(), &[1, 3], &mlp, config, 0.02).unwrap();
    let mut updates = 0;
    for k in 0..80 {
        let t = k as f64 * 0.02;
        let event = a.observe(&[0.1 * t.sin(), 0.1 * t.cos(), 0.05 * t, 0.05], &[t.cos()]).unwrap();
        if let Some(r) = event.update {
            updates += 1;
            assert!(r.loss_after <= r.loss_before, "step {k}: {r:?}");
        }
    }
    assert!(updates > 60, "{updates}");
    assert_eq!(a.stats().rejected_worse, 0);
}

/// The default pairs a label with the state the input was applied at; the authors' pairing
/// pairs it with the measured successor and takes the label's nominal acceleration there.
#[test]
fn label_pairing_chooses_the_state_and_keeps_the_label() {
    let observe = |pairing: LabelPairing| {
        let mlp = Mlp::new(&[5, 8, 2], Activation::Relu, 1).unwrap();
        let config = AdapterConfig {
            schedule: UpdateSchedule::Period(100.0),
            batch_size: 3,
            buffer_capacity: 10,
            label_pairing: pairing,
            ..AdapterConfig::default()
        };
        let mut a =
            Adapter::new(CartPole::new(CartPoleParams::nominal()).unwrap(), &[1, 3], &mlp, config, 0.02).unwrap();
        let states = [[0.0, 0.1, 0.2, 0.3], [0.01, 0.2, 0.25, 0.1], [0.03, 0.25, 0.26, -0.2], [0.06, 0.3, 0.25, -0.4]];
        for (k, x) in states.iter().enumerate() {
            a.observe(x, &[k as f64]).unwrap();
        }
        let (mut inputs, mut targets) = (vec![0.0; 3 * 5], vec![0.0; 3 * 2]);
        assert_eq!(a.buffer().newest(3, &mut inputs, &mut targets), 3);
        (states, inputs, targets)
    };
    let (states, pre, pre_targets) = observe(LabelPairing::PreStep);
    let (_, post, post_targets) = observe(LabelPairing::PostStep);
    let mut nominal = CartPole::new(CartPoleParams::nominal()).unwrap();
    for k in 0..3 {
        for (at, targets) in [(k, &pre_targets), (k + 1, &post_targets)] {
            let mut xdot = [0.0; 4];
            nominal.eval(&states[at], &[k as f64], &mut xdot).unwrap();
            for (c, &row) in [1usize, 3].iter().enumerate() {
                let expected = (states[k + 1][row] - states[k][row]) / 0.02 - xdot[row];
                assert!((targets[k * 2 + c] - expected).abs() < 1e-12, "sample {k} row {row}");
            }
        }
        assert_eq!(&pre[k * 5..k * 5 + 4], &states[k], "pre-step sample {k}");
        assert_eq!(&post[k * 5..k * 5 + 4], &states[k + 1], "post-step sample {k}");
        assert_eq!(pre[k * 5 + 4], k as f64);
        assert_eq!(post[k * 5 + 4], k as f64);
    }
}
