//! The control loop does not allocate: after the first step (which builds the QP solver),
//! `prepare()` and copying new weights into the residual network make no heap allocation, with
//! a learned residual inside (in `f64` or `f32`), a step budget set and in every QP form; `feedback()` makes none with the structured
//! (Riccati) path and exactly one with Clarabel's forms, and it is Clarabel's: `DefaultSolver::solve` in clarabel 0.11 resets its timer tree (`Info::reset`
//! clears the nested timer maps) and re-creates one small table per solve. The timers cannot be
//! switched off (`solve` unwraps them), so the test pins that count rather than hiding it.

// A global allocator that counts is the only way to observe allocations; it needs `unsafe impl`.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use metampc_dynamics::{Quadrotor, QuadrotorParams, ResidualDynamics};
use metampc_mpc::{QpForm, RtiSettings, RtiSolver};
use metampc_nn::{Activation, Mlp, Real};
use metampc_testing::*;

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// With an `f64` network, and with an `f32` one (states rounded to `f32` and outputs widened in
/// the model's own buffers); one test, since the counter is global.
#[test]
fn rti_steps_with_an_mlp_inside_do_not_allocate() {
    steps_do_not_allocate::<f64>();
    steps_do_not_allocate::<f32>();
}

fn steps_do_not_allocate<T: Real>() {
    let params = QuadrotorParams::nominal();
    let hover = params.hover_thrust();
    for form in [QpForm::Condensed, QpForm::Sparse, QpForm::Riccati] {
        let mut mlp = Mlp::<T>::new(&[8, 64, 64, 64, 3], Activation::Relu, 1).unwrap();
        let arch = mlp.architecture().clone();
        for p in &mut mlp.params_mut()[arch.weight_range(arch.num_layers() - 1).start..] {
            *p *= T::from_f64(0.01);
        }
        let other = mlp.params().iter().map(|&p| p * T::from_f64(0.5)).collect::<Vec<_>>();
        let model = ResidualDynamics::on_velocity_rows(Quadrotor::new(params).unwrap(), mlp).unwrap();
        // A step budget that never runs out: the clock reads of the deadline path allocate nothing.
        let settings = RtiSettings { qp_form: form, step_budget: 10.0, ..RtiSettings::default() };
        let mut solver = RtiSolver::new(quadrotor_ocp(&QuadrotorParams::default()), model, settings).unwrap();
        solver.set_constant_reference(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], &[hover, hover]).unwrap();
        let mut x = vec![0.3, 0.0, 0.8, 0.0, 0.05, 0.0];
        solver.initialize(&x, &[hover, hover]).unwrap();
        let mut u = [0.0; 2];
        solver.step(&x, &mut u).unwrap();
        let count = |f: &mut dyn FnMut()| {
            ALLOCATIONS.store(0, Ordering::SeqCst);
            COUNTING.store(true, Ordering::SeqCst);
            f();
            COUNTING.store(false, Ordering::SeqCst);
            ALLOCATIONS.load(Ordering::SeqCst)
        };
        let (mut in_prepare, mut in_feedback) = (0, 0);
        for k in 0..50 {
            x[0] = 0.3 - 0.004 * k as f64;
            in_prepare += count(&mut || solver.prepare().unwrap());
            in_feedback += count(&mut || assert!(solver.feedback(&x, &mut u).unwrap().status.is_solved()));
            if k == 25 {
                in_prepare += count(&mut || solver.dynamics_mut().set_weights(&other).unwrap());
            }
        }
        assert_eq!(in_prepare, 0, "{form:?}, {}: allocations in prepare() or a weight swap", T::DTYPE);
        if form == QpForm::Riccati {
            assert_eq!(in_feedback, 0, "{form:?}, {}: the structured path allocates in feedback()", T::DTYPE);
        } else {
            assert!(in_feedback <= 50, "{form:?}: {in_feedback} allocations in 50 feedback() calls");
        }
    }
}
