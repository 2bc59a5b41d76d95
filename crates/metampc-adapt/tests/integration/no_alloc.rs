//! A control step of the adaptive controller makes no heap allocation once the first steps have
//! built the QP solver, with an `f64` or an `f32` network: taking up new weights, the Riccati
//! MPC step, labelling, and an update run inline (the batch rounded to the network's dtype in
//! the trainer's own buffers) or handed to the background worker.
//!
//! Only the control thread's allocations are counted (a thread-local flag), so the worker's own
//! work does not enter; the hand-off to it does.

// A global allocator that counts is the only way to observe allocations; it needs `unsafe impl`.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use metampc_adapt::{AdaptiveController, ControllerSettings, UpdateMode, UpdateSchedule, Variant};
use metampc_core::Real;
use metampc_mpc::{QpForm, RtiSettings};
use metampc_nn::{Activation, Mlp};
use metampc_testing::{cartpole_ocp, nominal_cartpole, small_adapter};

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn note() {
    // `try_with`: a thread being torn down has no thread-locals left and is not counted.
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        }
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn counted(f: impl FnOnce()) -> usize {
    ALLOCATIONS.with(|n| n.set(0));
    COUNTING.with(|on| on.set(true));
    f();
    COUNTING.with(|on| on.set(false));
    ALLOCATIONS.with(|n| n.get())
}

/// Allocations in 150 control steps (after 5 unmeasured ones) of an MLP controller whose
/// network computes in `T`, updating on `schedule` as `mode`; also how many updates finished.
fn allocations_in_steps<T: Real>(schedule: UpdateSchedule, mode: UpdateMode) -> (usize, u64) {
    let settings = ControllerSettings {
        adapter: small_adapter(schedule, mode),
        rti: RtiSettings { qp_form: QpForm::Riccati, step_budget: 10.0, ..RtiSettings::default() },
        ..ControllerSettings::default()
    };
    let mlp = Mlp::<T>::new(&[5, 16, 16, 2], Activation::Relu, 3).unwrap();
    let mut c = AdaptiveController::new_as(Variant::Mlp, cartpole_ocp(), nominal_cartpole(), mlp, settings).unwrap();
    c.solver_mut().set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
    let state = |k: usize| {
        let t = k as f64 * 0.02;
        [0.2 * t.cos(), -0.1 * t.sin(), 0.05 * t.cos(), 0.02 * t.sin()]
    };
    c.start_episode(&state(0), &[0.0]).unwrap();
    let mut u = [0.0];
    for k in 0..5 {
        c.step(&state(k), &mut u).unwrap();
    }
    let mut allocations = 0;
    for k in 5..155 {
        allocations += counted(|| {
            c.step(&state(k), &mut u).unwrap();
        });
        if mode == UpdateMode::Background && k % 10 == 0 {
            // Lets the worker finish, so that weights arrive and new jobs start in the window.
            c.adapter().unwrap().wait_idle().unwrap();
        }
    }
    (allocations, c.adapter().unwrap().stats().updates)
}

#[test]
fn control_steps_do_not_allocate_with_f64_or_f32_networks() {
    assert_eq!(counted(|| drop(std::hint::black_box(vec![0u8; 16]))), 1, "the counter counts");
    for mode in [UpdateMode::Inline, UpdateMode::Background] {
        for schedule in [UpdateSchedule::EveryStep, UpdateSchedule::Period(0.2)] {
            let (double, updates64) = allocations_in_steps::<f64>(schedule, mode);
            let (single, updates32) = allocations_in_steps::<f32>(schedule, mode);
            assert_eq!((double, single), (0, 0), "{mode:?}, {schedule:?}: allocations (f64, f32)");
            assert!(updates64 >= 10 && updates32 >= 10, "{mode:?}, {schedule:?}: {updates64} / {updates32} updates");
        }
    }
}
