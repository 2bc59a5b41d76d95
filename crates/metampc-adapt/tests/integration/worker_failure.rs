//! A background worker that dies (here: a panic injected in the middle of an update) surfaces as
//! `AdaptError::WorkerStopped` on the next poll, observe and wait_idle, instead of an adapter
//! that counts every later update as skipped and a `wait_idle` that never returns; the
//! controller keeps the last good weights and can go on without adaptation.

use std::sync::mpsc;
use std::time::Duration;

use metampc_adapt::{AdaptError, Adapter, AdapterConfig, ControllerSettings, UpdateMode, UpdateSchedule};
use metampc_testing::{cartpole_controller, nominal_cartpole, small_adapter, small_mlp};

fn config() -> AdapterConfig {
    small_adapter(UpdateSchedule::EveryStep, UpdateMode::Background)
}

fn state(k: usize) -> [f64; 4] {
    let t = k as f64 * 0.02;
    [0.1 * t.sin(), 0.1 * t.cos(), 0.05 * t.sin(), 0.0]
}

/// Runs `f` on another thread and fails the test if it does not return within 10 s (a hang is
/// the defect under test, and must not hang the test suite).
fn within_10_s<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(10)).expect("returned within 10 s instead of hanging")
}

#[test]
fn a_dead_worker_is_reported_by_poll_observe_and_wait_idle() {
    let mut a = Adapter::new(nominal_cartpole(), &[1, 3], &small_mlp(), config(), 0.02).unwrap();
    a.inject_worker_fault();
    let mut started = false;
    for k in 0..11 {
        started |= a.observe(&state(k), &[0.0]).unwrap().update_started;
    }
    assert!(started, "an update starts once K samples exist");
    let a = within_10_s(move || {
        assert!(matches!(a.wait_idle(), Err(AdaptError::WorkerStopped)));
        a
    });
    let mut a = a;
    assert!(matches!(a.poll(), Err(AdaptError::WorkerStopped)));
    assert!(matches!(a.observe(&state(11), &[0.0]), Err(AdaptError::WorkerStopped)));
    assert!(matches!(a.poll(), Err(AdaptError::WorkerStopped)), "the error persists");
}

#[test]
fn a_healthy_worker_is_not_reported() {
    let mut a = Adapter::new(nominal_cartpole(), &[1, 3], &small_mlp(), config(), 0.02).unwrap();
    for k in 0..11 {
        a.observe(&state(k), &[0.0]).unwrap();
    }
    a.wait_idle().unwrap();
    let (report, weights) = a.poll().unwrap();
    assert!(report.is_some() && weights.is_some());
    assert!(a.poll().is_ok());
}

#[test]
fn the_controller_keeps_its_last_good_weights_and_can_go_on_without_adaptation() {
    let initial = small_mlp();
    let mut c = cartpole_controller(ControllerSettings { adapter: config(), ..ControllerSettings::default() });
    let mut u = [0.0];
    c.start_episode(&state(0), &[0.0]).unwrap();
    // A first update, delivered: these are the last good weights.
    let mut k = 0;
    while c.adapter().unwrap().stats().weights_delivered == 0 {
        c.step(&state(k), &mut u).unwrap();
        c.adapter().unwrap().wait_idle().unwrap();
        k += 1;
        assert!(k < 100, "a first update is delivered");
    }
    assert_ne!(c.solver().dynamics().mlp().params(), initial.params(), "the delivered update changed the weights");
    // The worker dies in the middle of its next update (one already running may still finish
    // and be delivered first).
    c.adapter_mut().unwrap().inject_worker_fault();
    let (mut c, last_good) = within_10_s(move || {
        let mut c = c;
        let mut u = [0.0];
        // Bounded by time, not by a count of steps: on a loaded machine the worker can take
        // many control steps to reach the update it dies in.
        let started = std::time::Instant::now();
        let mut j = 0;
        while started.elapsed() < Duration::from_secs(8) {
            let before = c.solver().dynamics().mlp().params().to_vec();
            match c.step(&state(k + j), &mut u) {
                Ok(_) => {}
                Err(AdaptError::WorkerStopped) => return (c, before),
                Err(e) => panic!("unexpected error {e}"),
            }
            j += 1;
            std::thread::sleep(Duration::from_millis(1));
        }
        panic!("the dead worker was never reported");
    });
    assert!(c.solver().dynamics().mlp().params() == &last_good[..], "the last good weights are kept");
    c.stop_adaptation();
    assert!(c.adapter().is_none());
    let report = c.step(&state(0), &mut u).unwrap();
    assert!(report.mpc.status.is_solved());
    assert!(u[0].is_finite());
}
