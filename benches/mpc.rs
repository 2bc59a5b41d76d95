//! RTI benchmarks: one `prepare()` + `feedback()` per iteration, N = 20, dt = 0.05, along a
//! recorded closed-loop trajectory (the state changes every call, the warm start is the real one).
//! Ids: `mpc/quadrotor_nominal_step`, `mpc/quadrotor_mlp_step` (residual [8, 64, 64, 64, 3]),
//! `mpc/cartpole_mlp_step` ([5, 64, 64, 64, 2]), `mpc/quadrotor_mlp_step_f32` and
//! `mpc/cartpole_mlp_step_f32` (the same residuals as float32 networks, the MPC still f64), and
//! `mpc/cartpole_nominal_step` and `mpc/cartpole_casadi_step` (the same nominal cart-pole, built in
//! and as CasADi's generated C compiled by `CompiledModel`, `tests/data/cartpole_casadi.c` of
//! metampc-dynamics; needs `cc` or `$CC`),
//! `mpc/quadrotor_nominal_step_clarabel` (the same QPs by Clarabel's sparse form instead of the
//! structured Riccati path) and `mpc/quadrotor_nominal_step_equilibrated` (Clarabel with its
//! equilibration, which goes stale along the trajectory). After each, the medians of the solver's own timings (linearization, condensing, QP
//! and its interior-point iterations) over the measured steps are printed, and for the MLP
//! steps the network products' flops per linearization (counted by the kernels) with the rate
//! and peak fraction they make over the whole median linearization.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use metampc::dynamics::{
    CartPole, CartPoleParams, CompileSettings, CompiledModel, CompiledModelSpec, Dynamics, MechanicalSystem, Quadrotor,
    QuadrotorParams, ResidualDynamics, Rk4,
};
use metampc::experiments::ocps;
use metampc::mpc::{Ocp, QpForm, QpSettings, RtiSettings, RtiSolver, Timings};
use metampc::nn::simd::count_gemm_flops;
use metampc::nn::{Dtype, Real};
use metampc::prelude::*;

fn quadrotor_ocp() -> Ocp {
    ocps::paper_quadrotor(&QuadrotorParams::default()).unwrap()
}

fn cartpole_ocp() -> Ocp {
    ocps::paper_cartpole().unwrap()
}

/// Runs the closed loop for `steps` control periods on a plant and records the measured states.
fn record<D: Dynamics, P: Dynamics>(
    solver: &mut RtiSolver<D>,
    plant: &mut P,
    x0: &[f64],
    steps: usize,
) -> Vec<Vec<f64>> {
    let (n, m) = (plant.state_dim(), plant.input_dim());
    let mut rk4 = Rk4::new(n, m, 5, 1).unwrap();
    let mut x = x0.to_vec();
    let mut u = vec![0.0; m];
    let mut next = vec![0.0; n];
    let mut states = Vec::with_capacity(steps);
    for _ in 0..steps {
        states.push(x.clone());
        solver.step(&x, &mut u).unwrap();
        rk4.step(plant, &x, &u, 0.02, &mut next).unwrap();
        x.copy_from_slice(&next);
    }
    states
}

/// A random residual network whose output layer is scaled down, so that the closed loop it sits
/// in behaves like one with a trained residual (the arithmetic is the same).
fn small_residual(sizes: &[usize], seed: u64) -> Mlp {
    let mut mlp = Mlp::new(sizes, Activation::Relu, seed).unwrap();
    let arch = mlp.architecture().clone();
    let last = arch.num_layers() - 1;
    for p in &mut mlp.params_mut()[arch.weight_range(last).start..] {
        *p *= 0.01;
    }
    mlp
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn bench_solver<D: Dynamics>(c: &mut Criterion, id: &str, solver: RtiSolver<D>, states: &[Vec<f64>]) {
    bench_solver_in(c, id, solver, states, Dtype::Float64);
}

/// [`bench_solver`] for a model whose network computes in `network` (the peak it is held
/// against: f32 has twice the lanes).
fn bench_solver_in<D: Dynamics>(
    c: &mut Criterion,
    id: &str,
    mut solver: RtiSolver<D>,
    states: &[Vec<f64>],
    network: Dtype,
) {
    let m = solver.ocp().input_dim();
    let mut u = vec![0.0; m];
    // The network's products in one step (all in the linearization; none for a nominal model).
    let (_, flops) = count_gemm_flops(|| solver.step(&states[0], &mut u).unwrap());
    let mut i = 0;
    let mut timings: Vec<Timings> = Vec::new();
    let mut solved = 0usize;
    let mut qp_iterations: Vec<f64> = Vec::new();
    c.bench_function(id, |b| {
        b.iter(|| {
            let report = solver.step(black_box(&states[i % states.len()]), &mut u).unwrap();
            i += 1;
            if timings.len() < 200_000 {
                timings.push(report.timings);
                qp_iterations.push(f64::from(report.qp_iterations));
                solved += usize::from(report.status.is_solved());
            }
            report
        })
    });
    if timings.is_empty() {
        return; // filtered out by the command line
    }
    assert!(solved * 100 >= timings.len() * 99, "{id}: only {solved} of {} steps solved", timings.len());
    let mut lin: Vec<f64> = timings.iter().map(|t| t.linearization_us).collect();
    let mut cond: Vec<f64> = timings.iter().map(|t| t.qp_build_us).collect();
    let mut qp: Vec<f64> = timings.iter().map(|t| t.qp_us).collect();
    let mut tot: Vec<f64> = timings.iter().map(|t| t.total_us).collect();
    println!(
        "{id}: {solved} of {} steps solved; medians: linearization {:.1} us, QP build {:.1} us, QP {:.1} us ({} interior-point iterations), total {:.1} us",
        timings.len(),
        median(&mut lin),
        median(&mut cond),
        median(&mut qp),
        median(&mut qp_iterations),
        median(&mut tot)
    );
    if flops > 0 {
        let path = metampc::nn::simd::active_path();
        let peak = match network {
            Dtype::Float64 => metampc::nn::simd::peak_fma_gflops_in::<f64>(path, 0.5),
            Dtype::Float32 => metampc::nn::simd::peak_fma_gflops_in::<f32>(path, 0.5),
        }
        .unwrap();
        let gflops = flops as f64 / (median(&mut lin) * 1e3);
        println!(
            "{id}: linearization [{path}, {network}]: {:.2} MFLOP of network products, {gflops:.1} GFLOP/s over the whole linearization = {:.0} % of the {peak:.1} GFLOP/s peak",
            flops as f64 * 1e-6,
            100.0 * gflops / peak
        );
    }
}

/// How far the real-time QP's first input is from the same QP solved to 1e-12: for every
/// recorded state, two solvers linearize at the same held plan (`x`, hover thrust) and each
/// solves that one QP. Printed per QP form, median and max over the states (in newtons).
fn real_time_accuracy<D: Dynamics>(
    form: QpForm,
    make: impl Fn(RtiSettings) -> RtiSolver<D>,
    states: &[Vec<f64>],
    u_hold: &[f64],
) {
    let tight = QpSettings { tolerance: 1e-12, max_iterations: 200, ..QpSettings::accurate() };
    let mut fast = make(RtiSettings { qp_form: form, ..RtiSettings::default() });
    let mut exact = make(RtiSettings { qp_form: form, qp: tight, ..RtiSettings::default() });
    let m = u_hold.len();
    let (mut u_fast, mut u_exact) = (vec![0.0; m], vec![0.0; m]);
    let mut errors: Vec<f64> = Vec::new();
    for x in states.iter().step_by(5) {
        fast.hold(x, u_hold).unwrap();
        exact.hold(x, u_hold).unwrap();
        let (a, b) = (fast.step(x, &mut u_fast).unwrap(), exact.step(x, &mut u_exact).unwrap());
        if a.status.is_solved() && b.status.is_solved() {
            errors.push(u_fast.iter().zip(&u_exact).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max));
        }
    }
    let worst = errors.iter().copied().fold(0.0, f64::max);
    println!(
        "real-time QP accuracy ({form:?}, tolerance {:.0e}): |u0 - u0 at 1e-12| median {:.1e} N, max {worst:.1e} N over {} QPs",
        QpSettings::real_time().tolerance,
        median(&mut errors),
        errors.len()
    );
}

fn benches(c: &mut Criterion) {
    let qp = QuadrotorParams::default();
    let hover_nominal = QuadrotorParams::nominal().hover_thrust();
    let x0 = [0.8, 0.05, 0.6, -0.05, 0.15, 0.0];
    let target = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];

    let nominal_with = |settings: RtiSettings| {
        let mut s =
            RtiSolver::new(quadrotor_ocp(), Quadrotor::new(QuadrotorParams::nominal()).unwrap(), settings).unwrap();
        s.set_constant_reference(&target, &[hover_nominal; 2]).unwrap();
        s.initialize(&x0, &[hover_nominal; 2]).unwrap();
        s
    };
    let nominal = || nominal_with(RtiSettings::default());
    let states = record(&mut nominal(), &mut Quadrotor::new(qp).unwrap(), &x0, 500);
    for form in [QpForm::Riccati, QpForm::Sparse] {
        real_time_accuracy(form, nominal_with, &states, &[hover_nominal; 2]);
    }
    bench_solver(c, "mpc/quadrotor_nominal_step", nominal(), &states);
    // The same QPs solved by Clarabel (the sparse form, the default before the structured path).
    let clarabel = RtiSettings { qp_form: QpForm::Sparse, ..RtiSettings::default() };
    bench_solver(c, "mpc/quadrotor_nominal_step_clarabel", nominal_with(clarabel), &states);
    // Clarabel with its equilibration, computed from the first QP (see `QpSettings`).
    let mut equilibrated = clarabel;
    equilibrated.qp.clarabel.equilibrate = true;
    equilibrated.offline_qp.clarabel.equilibrate = true;
    bench_solver(c, "mpc/quadrotor_nominal_step_equilibrated", nominal_with(equilibrated), &states);

    let mlp = small_residual(&[8, 64, 64, 64, 3], 7);
    let quadrotor = |mlp: &Mlp| {
        learned_solver(
            quadrotor_ocp(),
            Quadrotor::new(QuadrotorParams::nominal()),
            mlp,
            &target,
            &[hover_nominal; 2],
            &x0,
        )
    };
    let states = record(&mut quadrotor(&mlp), &mut Quadrotor::new(qp).unwrap(), &x0, 500);
    bench_solver(c, "mpc/quadrotor_mlp_step", quadrotor(&mlp), &states);
    // The same weights rounded to float32, on the same recorded states.
    let mlp32 = single_precision(&mlp);
    let quadrotor32 = learned_solver(
        quadrotor_ocp(),
        Quadrotor::new(QuadrotorParams::nominal()),
        &mlp32,
        &target,
        &[hover_nominal; 2],
        &x0,
    );
    bench_solver_in(c, "mpc/quadrotor_mlp_step_f32", quadrotor32, &states, Dtype::Float32);

    let cart_mlp = small_residual(&[5, 64, 64, 64, 2], 8);
    let cx0 = [1.2, 0.05, 0.15, -0.05];
    let cart = |mlp: &Mlp| {
        learned_solver(cartpole_ocp(), CartPole::new(CartPoleParams::nominal()), mlp, &[0.0; 4], &[0.0], &cx0)
    };
    // The nominal model is 0.66 x the plant, so the cart-pole runs against its own nominal
    // parameters here, as after adaptation.
    let states = record(&mut cart(&cart_mlp), &mut CartPole::new(CartPoleParams::nominal()).unwrap(), &cx0, 500);
    bench_solver(c, "mpc/cartpole_mlp_step", cart(&cart_mlp), &states);
    let cart32 = learned_solver(
        cartpole_ocp(),
        CartPole::new(CartPoleParams::nominal()),
        &single_precision(&cart_mlp),
        &[0.0; 4],
        &[0.0],
        &cx0,
    );
    bench_solver_in(c, "mpc/cartpole_mlp_step_f32", cart32, &states, Dtype::Float32);
}

/// The RTI solver of `ocp` on `nominal` plus `mlp` on its velocity rows, tracking the constant
/// reference (`target`, `hover`) and initialized at `x0`.
fn learned_solver<N: MechanicalSystem, T: Real, E: std::fmt::Debug>(
    ocp: Ocp,
    nominal: Result<N, E>,
    mlp: &Mlp<T>,
    target: &[f64],
    hover: &[f64],
    x0: &[f64],
) -> RtiSolver<ResidualDynamics<N, T>> {
    let model = ResidualDynamics::on_velocity_rows(nominal.unwrap(), mlp.clone()).unwrap();
    let mut s = RtiSolver::new(ocp, model, RtiSettings::default()).unwrap();
    s.set_constant_reference(target, hover).unwrap();
    s.initialize(x0, hover).unwrap();
    s
}

/// `mlp` as a float32 network (each weight rounded to nearest).
fn single_precision(mlp: &Mlp) -> Mlp<f32> {
    let params = mlp.params().iter().map(|&p| p as f32).collect();
    Mlp::from_params(mlp.architecture().clone(), params).unwrap()
}

/// The nominal cart-pole, built in and compiled from CasADi's C, on the same recorded states:
/// the two ids run back to back so that their ratio is measured under the same load.
fn compiled_benches(c: &mut Criterion) {
    let source =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/metampc-dynamics/tests/data/cartpole_casadi.c");
    let cache = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/compiled-models");
    let spec = CompiledModelSpec::new(4, 1, "metampc_f").with_jacobian("metampc_f_jac").with_velocity_rows(vec![1, 3]);
    let compiled = CompiledModel::from_c_file(&source, &spec, &CompileSettings::new(cache)).unwrap();
    let cx0 = [1.2, 0.05, 0.15, -0.05];
    fn solver<D: Dynamics>(model: D, x0: &[f64]) -> RtiSolver<D> {
        let mut s = RtiSolver::new(cartpole_ocp(), model, RtiSettings::default()).unwrap();
        s.set_constant_reference(&[0.0; 4], &[0.0]).unwrap();
        s.initialize(x0, &[0.0]).unwrap();
        s
    }
    let builtin = || CartPole::new(CartPoleParams::nominal()).unwrap();
    // Against its own parameters, as the MLP bench does.
    let states = record(&mut solver(builtin(), &cx0), &mut builtin(), &cx0, 500);
    bench_solver(c, "mpc/cartpole_nominal_step", solver(builtin(), &cx0), &states);
    bench_solver(c, "mpc/cartpole_casadi_step", solver(compiled, &cx0), &states);
}

criterion_group!(mpc, benches, compiled_benches);
criterion_main!(mpc);
