//! Deadlines hold on every QP form. The quadrotor MPC with the paper's `[8, 64, 64, 64, 3]`
//! residual is first run without limits along a closed loop; the same measurements are then
//! replayed
//! - with `QpSettings::time_limit` at 0.3 times the median QP time: every `feedback()` must
//!   return within the limit plus one interior-point iteration;
//! - with `RtiSettings::step_budget` at 0.3 times the median step: every `step()` must return
//!   within the budget plus one batched RK stage, the QP build or one interior-point iteration, whichever is
//!   longer (the points where the deadline is read; `rti.rs`, "Step budget").
//!
//! "One iteration" is the slowest of the unlimited run, by the CPU time of its feedback calls
//! over their iterations; likewise for an RK stage and the QP build. 20 us cover the work
//! after the QP (the step, its cost, the report). A call counts as in time if its wall time or its thread's CPU time is within
//! the bound: a preempted thread has a long wall time and a short CPU time (the solver saw its
//! deadline pass and stopped), an overrun has both long. The timed tests take turns (one lock),
//! so that they do not slow each other down.
//!
//! On a shared machine a call now and then runs slowly from start to end, on CPU time too
//! (cold caches after a preemption, a busy sibling core): up to 2 in 100 calls may take up to
//! four iterations past the limit, none more. A loaded machine can exceed that for a whole
//! replay (another tenant preempting the virtual CPU shows in the thread's CPU time too), so a
//! replay that breaks it is run again, up to three in all, each with the same bounds. A solver
//! that ignored its deadline would be late in every call of every replay (the limit is 0.3
//! times the median).

#![allow(unsafe_code)] // clock_gettime, for the thread's CPU clock

use std::sync::Mutex;
use std::time::Instant;

use metampc_dynamics::{Quadrotor, QuadrotorParams, ResidualDynamics};
use metampc_mpc::{QpFailure, QpForm, QpLimit, QpSettings, RtiSettings, RtiSolver, SolverStatus, StepReport};
use metampc_nn::{Activation, Mlp};
use metampc_testing::*;

/// Work after the deadline that is not an iteration: the step, its cost, the report (us).
const OVERHEAD_US: f64 = 20.0;
const STEPS: usize = 150;
/// Calls in a hundred that may be late by more than one iteration (module docs).
const LATE_PER_HUNDRED: usize = 2;
/// Iterations past the limit that no call may exceed.
const MOST_ITERATIONS_LATE: f64 = 4.0;
/// Replays of the limited run before a timed check fails (module docs).
const REPLAYS: usize = 3;
/// Held by every test that times calls.
static TIMING: Mutex<()> = Mutex::new(());

fn thread_cpu_us() -> f64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `t` is a valid timespec to write; the clock id is a constant Linux defines.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    assert_eq!(rc, 0, "no thread CPU clock");
    t.tv_sec as f64 * 1e6 + t.tv_nsec as f64 * 1e-3
}

/// Runs `f`, returning its result and the shorter of its wall and thread CPU times (us).
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let (cpu0, t0) = (thread_cpu_us(), Instant::now());
    let out = f();
    let wall = t0.elapsed().as_secs_f64() * 1e6;
    (out, wall.min(thread_cpu_us() - cpu0))
}

fn solver(form: QpForm, settings: RtiSettings) -> RtiSolver<ResidualDynamics<Quadrotor>> {
    let params = QuadrotorParams::nominal();
    let mut mlp = Mlp::new(&[8, 64, 64, 64, 3], Activation::Relu, 7).unwrap();
    let arch = mlp.architecture().clone();
    for p in &mut mlp.params_mut()[arch.weight_range(arch.num_layers() - 1).start..] {
        *p *= 0.01;
    }
    let model = ResidualDynamics::on_velocity_rows(Quadrotor::new(params).unwrap(), mlp).unwrap();
    let settings = RtiSettings { qp_form: form, ..settings };
    let mut s = RtiSolver::new(quadrotor_ocp(&QuadrotorParams::default()), model, settings).unwrap();
    let hover = params.hover_thrust();
    s.set_constant_reference(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], &[hover, hover]).unwrap();
    s.initialize(&X0, &[hover, hover]).unwrap();
    s
}

const X0: [f64; 6] = [0.3, 0.0, 0.8, 0.0, 0.05, 0.0];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The unlimited run: the measured states, the reports, and the CPU times of `prepare()` and
/// `feedback()` (us).
struct Unlimited {
    states: Vec<[f64; 6]>,
    reports: Vec<StepReport>,
    prepare_cpu: Vec<f64>,
    feedback_cpu: Vec<f64>,
}

impl Unlimited {
    fn run(form: QpForm) -> Self {
        let mut s = solver(form, RtiSettings::default());
        let mut plant = Simulator::new(Quadrotor::new(QuadrotorParams::default()).unwrap(), &X0);
        let mut run =
            Self { states: Vec::new(), reports: Vec::new(), prepare_cpu: Vec::new(), feedback_cpu: Vec::new() };
        let mut u = [0.0; 2];
        for _ in 0..STEPS {
            let x: [f64; 6] = plant.x.clone().try_into().unwrap();
            let ((), prepare) = timed(|| s.prepare().unwrap());
            let (report, feedback) = timed(|| s.feedback(&x, &mut u).unwrap());
            assert!(report.status.is_solved() && !report.out_of_budget, "{form:?}: {report:?}");
            run.states.push(x);
            run.reports.push(report);
            run.prepare_cpu.push(prepare);
            run.feedback_cpu.push(feedback);
            plant.step(&u, 0.05);
        }
        run
    }

    /// The slowest time of one interior-point iteration (us).
    fn qp_iteration(&self) -> f64 {
        let calls = self.reports.iter().zip(&self.feedback_cpu).skip(1); // the first builds Clarabel's solver
        let per = calls.map(|(r, &t)| t / f64::from(r.qp_iterations.max(1)));
        per.fold(0.0, f64::max)
    }

    /// The slowest batched RK stage, and QP build (us); each part of `prepare()` is at most
    /// `prepare()`'s CPU time.
    fn prepare_parts(&self) -> (f64, f64) {
        let parts = self.reports.iter().zip(&self.prepare_cpu).skip(1); // the first builds Clarabel's solver
        let rk_stage = parts.clone().map(|(r, &t)| r.timings.linearization_us.min(t) / 4.0);
        let build = parts.map(|(r, &t)| r.timings.qp_build_us.min(t));
        (rk_stage.fold(0.0, f64::max), build.fold(0.0, f64::max))
    }

    fn median_feedback(&self) -> f64 {
        median(self.feedback_cpu.clone())
    }

    fn median_step(&self) -> f64 {
        median(self.prepare_cpu.iter().zip(&self.feedback_cpu).map(|(p, f)| p + f).collect())
    }

    fn describe(&self, form: QpForm) {
        let m = |f: &dyn Fn(&StepReport) -> f64| median(self.reports.iter().map(f).collect());
        let (rk_stage, build) = self.prepare_parts();
        eprintln!(
            "{form:?} without limits, median CPU: prepare {:.1} us, feedback {:.1} us in {:.0} iterations; \
             slowest iteration {:.1} us, RK stage {rk_stage:.1} us, QP build {build:.1} us",
            median(self.prepare_cpu.clone()),
            self.median_feedback(),
            m(&|r| f64::from(r.qp_iterations)),
            self.qp_iteration(),
        );
    }
}

/// Whether calls kept to `limit_us`, each `(took, one iteration)` in us (module docs).
fn in_time(what: &str, limit_us: f64, calls: &[(f64, f64)]) -> Result<(), String> {
    let late_by = |&(took, unit): &(f64, f64)| (took - limit_us - OVERHEAD_US) / unit;
    let late: Vec<f64> = calls.iter().map(late_by).filter(|&n| n > 1.0).collect();
    let worst = calls.iter().map(late_by).fold(f64::NEG_INFINITY, f64::max);
    eprintln!("{what}: {} of {} calls more than one iteration late, the latest by {worst:.2}", late.len(), calls.len());
    if late.len() * 100 > LATE_PER_HUNDRED * calls.len() {
        return Err(format!(
            "{what}: {} of {} calls more than one iteration past the limit (by {late:.2?})",
            late.len(),
            calls.len()
        ));
    }
    if worst > MOST_ITERATIONS_LATE {
        return Err(format!("{what}: a call {worst:.2} iterations past the limit"));
    }
    Ok(())
}

/// Runs `replay` until it keeps its bounds, at most [`REPLAYS`] times (module docs).
fn in_some_replay(what: &str, mut replay: impl FnMut() -> Result<(), String>) {
    let mut failures = Vec::new();
    for _ in 0..REPLAYS {
        match replay() {
            Ok(()) => return,
            Err(e) => {
                eprintln!("{e}; replaying");
                failures.push(e);
            }
        }
    }
    panic!("{what}: out of bounds in every one of {REPLAYS} replays: {failures:#?}");
}

#[test]
fn the_qp_time_limit_holds_on_every_form() {
    let _turn = TIMING.lock().unwrap_or_else(|e| e.into_inner());
    for form in [QpForm::Riccati, QpForm::Sparse, QpForm::Condensed] {
        let run = Unlimited::run(form);
        run.describe(form);
        let qp_us = run.median_feedback();
        let limit_us = 0.3 * qp_us;
        let iteration = run.qp_iteration();
        let qp = QpSettings { time_limit: limit_us * 1e-6, ..QpSettings::real_time() };
        let what = format!("{form:?} QP time limit");
        in_some_replay(&what, || {
            let mut s = solver(form, RtiSettings { qp, ..RtiSettings::default() });
            let (mut u, mut calls, mut stopped) = ([0.0; 2], Vec::new(), 0);
            for x in &run.states {
                s.prepare().unwrap();
                let (report, took) = timed(|| s.feedback(x, &mut u).unwrap());
                calls.push((took, iteration));
                let at_limit = matches!(
                    report.status,
                    SolverStatus::Acceptable(QpLimit::Time) | SolverStatus::Fallback(QpFailure::MaxTime)
                );
                stopped += usize::from(at_limit);
                assert!(!report.out_of_budget, "{form:?}: no step budget was set");
                assert!(u.iter().all(|v| v.is_finite()));
            }
            eprintln!(
                "{form:?}: median QP {qp_us:.1} us, limit {limit_us:.1} us, slowest iteration {iteration:.1} us, \
                 {stopped} of {} stopped at it",
                run.states.len()
            );
            if stopped <= run.states.len() / 2 {
                return Err(format!("{what}: a limit of 0.3x the median stopped only {stopped}"));
            }
            in_time(&what, limit_us, &calls)
        });
    }
}

#[test]
fn the_step_budget_holds_on_every_form() {
    let _turn = TIMING.lock().unwrap_or_else(|e| e.into_inner());
    for form in [QpForm::Riccati, QpForm::Sparse, QpForm::Condensed] {
        let run = Unlimited::run(form);
        let step_us = run.median_step();
        let budget_us = 0.3 * step_us;
        let (rk_stage, build) = run.prepare_parts();
        let unit = rk_stage.max(build).max(run.qp_iteration());
        let what = format!("{form:?} step budget");
        in_some_replay(&what, || {
            let mut s = solver(form, RtiSettings { step_budget: budget_us * 1e-6, ..RtiSettings::default() });
            let (mut u, mut calls, mut over) = ([0.0; 2], Vec::new(), 0);
            for x in &run.states {
                let (report, took) = timed(|| s.step(x, &mut u).unwrap());
                calls.push((took, unit));
                // Stopped at the deadline: the status says so, and so does the report.
                let stopped = matches!(
                    report.status,
                    SolverStatus::Acceptable(QpLimit::Time) | SolverStatus::Fallback(QpFailure::MaxTime)
                );
                assert!(!stopped || report.out_of_budget, "{form:?}: stopped at the deadline but {report:?}");
                over += usize::from(stopped);
                assert!(u.iter().all(|v| v.is_finite()));
            }
            eprintln!(
                "{form:?}: median step {step_us:.1} us, budget {budget_us:.1} us, one unit {unit:.1} us, {over} of {} \
                 stopped at it",
                run.states.len()
            );
            if over <= run.states.len() / 2 {
                return Err(format!("{what}: a budget of 0.3x the median stopped only {over} steps"));
            }
            in_time(&what, budget_us, &calls)
        });
    }
}

#[test]
fn a_budget_that_fits_changes_nothing_and_prepare_feedback_share_it() {
    // A budget far above the step's time gives the same plan as none, to the bit.
    for form in [QpForm::Riccati, QpForm::Sparse, QpForm::Condensed] {
        let run = Unlimited::run(form);
        let mut s = solver(form, RtiSettings { step_budget: 10.0, ..RtiSettings::default() });
        let mut u = [0.0; 2];
        for (x, unlimited) in run.states.iter().zip(&run.reports) {
            s.prepare().unwrap();
            let report = s.feedback(x, &mut u).unwrap();
            assert_eq!((report.status, report.qp_iterations), (unlimited.status, unlimited.qp_iterations));
            assert_eq!(report.cost.to_bits(), unlimited.cost.to_bits(), "{form:?}");
            assert!(!report.out_of_budget);
        }
    }
    // The time between prepare() and feedback() does not count; prepare's compute does.
    let mut s = solver(QpForm::Riccati, RtiSettings { step_budget: 0.05, ..RtiSettings::default() });
    let mut u = [0.0; 2];
    s.prepare().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(80));
    let report = s.feedback(&X0, &mut u).unwrap();
    assert!(report.status.is_solved() && !report.out_of_budget, "{report:?}");
}

#[test]
fn a_step_by_an_instant_already_past_falls_back_at_once() {
    let _turn = TIMING.lock().unwrap_or_else(|e| e.into_inner());
    let mut s = solver(QpForm::Riccati, RtiSettings::default());
    let mut u = [0.0; 2];
    let (report, took) = timed(|| s.step_by(&X0, &mut u, Instant::now()).unwrap());
    assert_eq!(report.status, SolverStatus::Fallback(QpFailure::MaxTime));
    assert!(report.out_of_budget && report.qp_iterations == 0, "{report:?}");
    assert!(took < 200.0, "{took:.1} us for a step with no time");
    let hover = QuadrotorParams::nominal().hover_thrust();
    assert_eq!(u, [hover, hover], "the held plan's input");
    // The next step has time again and solves.
    let report = s.step(&X0, &mut u).unwrap();
    assert!(report.status.is_solved() && !report.out_of_budget, "{report:?}");
}

#[test]
fn a_budget_must_be_positive() {
    for bad in [0.0, -1.0, f64::NAN] {
        let settings = RtiSettings { step_budget: bad, ..RtiSettings::default() };
        let err = settings.validate().unwrap_err().to_string();
        assert!(err.contains("step_budget"), "{err}");
    }
}

/// Interrupts at its `n`-th question.
struct AtCall {
    n: usize,
    asked: std::sync::atomic::AtomicUsize,
}

impl metampc_core::Interrupt for AtCall {
    fn requested(&self) -> bool {
        self.asked.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1 >= self.n
    }
}

#[test]
fn an_interrupted_solve_leaves_no_stale_qp_behind() {
    // Stopped before its third SQP iteration: the QP of the second is built but belongs to the
    // plan before it, so a feedback without a new prepare() has nothing to solve.
    let mut s = solver(QpForm::Riccati, RtiSettings::default());
    let stop = AtCall { n: 3, asked: 0.into() };
    assert!(matches!(s.solve_interruptible(&X0, &stop), Err(metampc_mpc::MpcError::Interrupted(_))));
    let mut u = [0.0; 2];
    let report = s.feedback(&X0, &mut u).unwrap();
    assert_eq!(report.status, SolverStatus::Fallback(QpFailure::NotPrepared), "{report:?}");
    assert!(!report.out_of_budget && u.iter().all(|v| v.is_finite()));
}

#[test]
fn a_preparation_out_of_time_is_forgotten_when_the_plan_changes() {
    let mut s = solver(QpForm::Riccati, RtiSettings { step_budget: 1e-9, ..RtiSettings::default() });
    s.prepare().unwrap(); // out of time at once
    let hover = QuadrotorParams::nominal().hover_thrust();
    s.hold(&X0, &[hover, hover]).unwrap();
    let mut u = [0.0; 2];
    let report = s.feedback(&X0, &mut u).unwrap();
    assert_eq!(report.status, SolverStatus::Fallback(QpFailure::NotPrepared), "{report:?}");
    // A feedback with no preparation is not charged a preparation's time.
    let mut s = solver(QpForm::Riccati, RtiSettings { step_budget: 10.0, ..RtiSettings::default() });
    s.step(&X0, &mut u).unwrap();
    let report = s.feedback(&X0, &mut u).unwrap();
    assert_eq!(report.status, SolverStatus::Fallback(QpFailure::NotPrepared));
    assert!(!report.out_of_budget, "{report:?}");
}
