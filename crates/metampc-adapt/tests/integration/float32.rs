//! The adapter and the controller with an `f32` network: each update is an `f32` fine-tune of
//! the batch rounded to `f32`, bit for bit; the background worker computes the same; a sample
//! that `f32` cannot hold is refused as a non-finite update, and a state beyond `f32`'s range
//! sends the controller to the nominal model instead of putting a NaN into the MPC.

use metampc_adapt::{
    AdaptationEvent, Adapter, AdapterConfig, AdaptiveController, ControllerSettings, ModelInUse, UpdateMode,
    UpdateOutcome, UpdateSchedule, Variant,
};
use metampc_dynamics::{CartPole, CartPoleParams};
use metampc_mpc::QpFailure;
use metampc_nn::{Activation, Adam, AdamConfig, FineTuner, Loss, Mlp, Samples};
use metampc_testing::{Simulator, cartpole_ocp, nominal_cartpole, small_adapter};

const SIZES: [usize; 4] = [5, 32, 32, 2];

fn config(mode: UpdateMode) -> AdapterConfig {
    AdapterConfig {
        schedule: UpdateSchedule::EveryStep,
        epochs: 5,
        batch_size: 10,
        buffer_capacity: 50,
        optimizer: AdamConfig::with_lr(1e-3),
        mode,
        ..AdapterConfig::default()
    }
}

fn adapter(mode: UpdateMode) -> Adapter<CartPole, f32> {
    let mlp = Mlp::<f32>::new(&SIZES, Activation::Relu, 3).unwrap();
    Adapter::new_as(CartPole::new(CartPoleParams::nominal()).unwrap(), &[1, 3], &mlp, config(mode), 0.02).unwrap()
}

fn state(k: usize) -> [f64; 4] {
    let t = k as f64 * 0.02;
    [t.sin(), t.cos(), 0.1 * t.sin(), 0.1 * t.cos()]
}

fn feed(a: &mut Adapter<CartPole, f32>, steps: std::ops::Range<usize>) -> Vec<AdaptationEvent> {
    steps.map(|k| a.observe(&state(k), &[(k as f64 * 0.02).cos()]).unwrap()).collect()
}

/// Each update is `E` Adam steps in `f32` on the newest `K` samples rounded to `f32`, from the
/// weights and the Adam state the previous update ended with: the same bits as a `FineTuner`
/// and an `Adam` in `f32` run by hand on those batches.
#[test]
fn f32_updates_are_f32_fine_tunes_of_the_rounded_batch_bit_for_bit() {
    let mut a = adapter(UpdateMode::Inline);
    let mut by_hand = Mlp::<f32>::new(&SIZES, Activation::Relu, 3).unwrap();
    let mut tuner = FineTuner::<f32>::new(by_hand.architecture(), 10, Loss::Mse);
    let mut adam = Adam::<f32>::new(AdamConfig::with_lr(1e-3)).unwrap();
    let (mut inputs, mut targets) = (vec![0.0; 10 * 5], vec![0.0; 10 * 2]);
    let mut updates = 0;
    for k in 0..16 {
        let event = feed(&mut a, k..k + 1)[0];
        let Some(report) = event.update else { continue };
        updates += 1;
        assert_eq!(report.outcome, UpdateOutcome::Accepted, "{report:?}");
        assert_eq!(a.buffer().newest(10, &mut inputs, &mut targets), 10);
        let x: Vec<f32> = inputs.iter().map(|&v| v as f32).collect();
        let y: Vec<f32> = targets.iter().map(|&v| v as f32).collect();
        let fit = tuner.fit(&mut by_hand, &mut adam, Samples::new(&x, &y), 5).unwrap();
        assert_eq!((report.loss_before, report.loss_after), (fit.loss_before, fit.loss_after));
        let weights = a.poll().unwrap().1.expect("accepted weights are handed over");
        let bits = |w: &[f32]| w.iter().map(|v| v.to_bits()).collect::<Vec<u32>>();
        assert_eq!(bits(weights), bits(by_hand.params()), "update {updates}");
    }
    assert_eq!(updates, 6);
}

#[test]
fn f32_background_and_inline_compute_the_same_update() {
    let mut inline = adapter(UpdateMode::Inline);
    let mut background = adapter(UpdateMode::Background);
    let events = feed(&mut inline, 0..11);
    feed(&mut background, 0..11);
    background.wait_idle().unwrap();
    let (report, weights) = background.poll().unwrap();
    assert_eq!(report.unwrap().loss_after, events[10].update.unwrap().loss_after);
    assert_eq!(weights.unwrap(), inline.poll().unwrap().1.unwrap());
}

/// A measured cart position of 1e39 is a finite `f64` but beyond `f32::MAX`: the update whose
/// batch holds it is refused as non-finite before any step, and the weights handed over later
/// continue from the last good ones, finite.
#[test]
fn a_sample_beyond_f32_range_is_a_non_finite_update_not_a_nan() {
    let mut a = adapter(UpdateMode::Inline);
    feed(&mut a, 0..15);
    let good = a.poll().unwrap().1.unwrap().to_vec();
    let event = a.observe(&[1e39, 0.9, 0.0, 0.1], &[0.0]).unwrap();
    assert_eq!(event.update.unwrap().outcome, UpdateOutcome::Accepted, "the huge state is not in a sample yet");
    let weights_before = a.poll().unwrap().1.unwrap().to_vec();
    assert_ne!(weights_before, good);
    let event = a.observe(&[0.1, 0.9, 0.0, 0.1], &[0.0]).unwrap();
    let report = event.update.unwrap();
    assert_eq!(report.outcome, UpdateOutcome::RejectedNonFinite, "{report:?}");
    assert!(report.loss_before.is_nan() && report.loss_after.is_nan());
    assert!(a.poll().unwrap().1.is_none(), "no weights from a refused update");
    assert_eq!(a.stats().rejected_non_finite, 1);
    // Ten more samples push the huge one out of the batch; updates resume from the good weights.
    let events = feed(&mut a, 100..111);
    let outcomes: Vec<UpdateOutcome> = events.iter().map(|e| e.update.unwrap().outcome).collect();
    assert!(outcomes[..9].iter().all(|&o| o == UpdateOutcome::RejectedNonFinite), "{outcomes:?}");
    assert_eq!(outcomes[10], UpdateOutcome::Accepted, "{outcomes:?}");
    let after = a.poll().unwrap().1.unwrap();
    assert!(after.iter().all(|v| v.is_finite()));
}

fn f32_controller(variant: Variant) -> AdaptiveController<CartPole, f32> {
    let adapter = small_adapter(UpdateSchedule::EveryStep, UpdateMode::Inline);
    let settings = ControllerSettings { adapter, ..ControllerSettings::default() };
    let mlp = Mlp::<f32>::new(&[5, 16, 16, 2], Activation::Relu, 3).unwrap();
    let mut c = AdaptiveController::new_as(variant, cartpole_ocp(), nominal_cartpole(), mlp, settings).unwrap();
    c.solver_mut().set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
    c
}

/// A cart position beyond `f32::MAX` makes the `f32` network's output infinite: the learned
/// linearization fails and the step is solved on the nominal model, with a finite input.
#[test]
fn a_state_beyond_f32_range_degrades_to_the_nominal_model() {
    let mut c = f32_controller(Variant::Mlp);
    let x = [1e39, 0.0, 0.05, 0.0];
    c.start_episode(&x, &[0.0]).unwrap();
    let mut u = [0.0];
    let report = c.step(&x, &mut u).unwrap();
    assert_eq!(report.model, ModelInUse::Nominal, "{report:?}");
    assert_eq!(report.learned_failure, Some(QpFailure::LinearizationFailed), "{report:?}");
    assert!(u[0].is_finite(), "{u:?}");
}

/// The `f32` controller in closed loop on the true cart-pole (fine-step RK4) keeps updating and
/// keeps the pole up, as the `f64` one does, with inputs within 1e-3 of its.
#[test]
fn an_f32_controller_follows_the_f64_one() {
    let mut single = f32_controller(Variant::Mlp);
    let adapter = small_adapter(UpdateSchedule::EveryStep, UpdateMode::Inline);
    let mut double = metampc_testing::cartpole_controller(ControllerSettings { adapter, ..Default::default() });
    double.solver_mut().set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
    let x0 = [0.1, 0.0, 0.1, 0.0];
    let plant = || Simulator::new(CartPole::new(CartPoleParams::default()).unwrap(), &x0);
    let mut plants = [plant(), plant()];
    single.start_episode(&x0, &[0.0]).unwrap();
    double.start_episode(&x0, &[0.0]).unwrap();
    let (mut u32_, mut u64_) = ([0.0], [0.0]);
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        let r32 = single.step(&plants[0].x.clone(), &mut u32_).unwrap();
        let r64 = double.step(&plants[1].x.clone(), &mut u64_).unwrap();
        assert_eq!(r32.model, ModelInUse::Learned);
        assert_eq!(r32.mpc.status.is_solved(), r64.mpc.status.is_solved());
        worst = worst.max((u32_[0] - u64_[0]).abs());
        plants[0].step(&u32_, 0.02);
        plants[1].step(&u64_, 0.02);
    }
    assert!(worst < 1e-3, "inputs differ by {worst}");
    assert!(single.adapter().unwrap().stats().accepted > 80, "{:?}", single.adapter().unwrap().stats());
    assert!(plants[0].x[2].abs() < 0.1, "{:?}", plants[0].x);
}
