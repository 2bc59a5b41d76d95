//! The structured path (Riccati interior point) against Clarabel on thousands of random
//! box-constrained OCP QPs: feasible, infeasible, degenerate and badly scaled.
//!
//! Each problem has affine dynamics `xdot = F x + G u + c`, so its RK4 map is affine and one
//! real-time iteration from any guess solves the whole problem as one QP. Both solvers get the
//! accurate QP settings (tolerance 1e-10). On every problem either both give the same plan to
//! 1e-8 (relative to the plan's magnitude; against Clarabel solved to 1e-13) and the same bound
//! multipliers, or both fail; and the structured path itself (not its Clarabel fallback) must
//! solve at least 99.5 % of the feasible and degenerate problems, 99 % of the badly scaled and
//! 95 % of the wide ones (the rest are solved by its Clarabel fallback; the counts are printed).

use metampc_core::Rng;
use metampc_dynamics::{Dynamics, DynamicsError};
use metampc_mpc::{Ocp, QpFailure, QpForm, QpSettings, RtiSettings, RtiSolver, SolverStatus};
use metampc_testing::{cartpole_ocp, cartpole_ocp_builder};

#[derive(Clone)]
struct Affine {
    n: usize,
    m: usize,
    f: Vec<f64>,
    g: Vec<f64>,
    c: Vec<f64>,
}

impl Dynamics for Affine {
    fn state_dim(&self) -> usize {
        self.n
    }
    fn input_dim(&self) -> usize {
        self.m
    }
    fn eval(&mut self, x: &[f64], u: &[f64], xdot: &mut [f64]) -> Result<(), DynamicsError> {
        let (n, m) = (self.n, self.m);
        for i in 0..n {
            xdot[i] = self.c[i]
                + (0..n).map(|j| self.f[i * n + j] * x[j]).sum::<f64>()
                + (0..m).map(|j| self.g[i * m + j] * u[j]).sum::<f64>();
        }
        Ok(())
    }
    fn eval_with_jacobians(
        &mut self,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut [f64],
        dfdu: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.eval(x, u, xdot)?;
        dfdx.copy_from_slice(&self.f);
        dfdu.copy_from_slice(&self.g);
        Ok(())
    }
}

/// What kind of random problem.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    /// Moderate bounds, often active.
    Feasible,
    /// State bounds that the dynamics cannot meet from `x0` (the state starts far outside).
    Infeasible,
    /// The unconstrained optimum sits exactly on an input bound (zero state, zero reference,
    /// bound at zero): strict complementarity fails.
    Degenerate,
    /// Weights and dynamics spread over six orders of magnitude.
    BadlyScaled,
    /// Like `Feasible` with 9 to 30 states and up to 10 inputs (the wider compiled rows).
    Wide,
}

fn psd(rng: &mut Rng, d: usize, floor: f64, spread: &[f64]) -> Vec<f64> {
    let l: Vec<f64> = (0..d * d).map(|_| rng.normal()).collect();
    let mut w = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..d {
            w[i * d + j] = spread[i] * spread[j] * (0..d).map(|p| l[i * d + p] * l[j * d + p]).sum::<f64>() / d as f64;
        }
        w[i * d + i] += floor * spread[i] * spread[i];
    }
    w
}

fn problem(seed: u64, kind: Kind) -> (Ocp, Affine, Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut rng = Rng::new(seed);
    let (n, m) = if kind == Kind::Wide {
        (9 + (rng.uniform() * 22.0) as usize, 1 + (rng.uniform() * 10.0) as usize)
    } else {
        (1 + (rng.uniform() * 6.0) as usize, 1 + (rng.uniform() * 3.0) as usize)
    };
    let horizon = 3 + (rng.uniform() * 15.0) as usize;
    let spread_x: Vec<f64> =
        (0..n).map(|_| if kind == Kind::BadlyScaled { 10f64.powf(rng.uniform() * 6.0 - 3.0) } else { 1.0 }).collect();
    let spread_u: Vec<f64> =
        (0..m).map(|_| if kind == Kind::BadlyScaled { 10f64.powf(rng.uniform() * 4.0 - 2.0) } else { 1.0 }).collect();
    let f: Vec<f64> = (0..n * n).map(|_| rng.normal() * 0.8 / (n as f64 / 6.0).max(1.0).sqrt()).collect();
    let g: Vec<f64> = (0..n * m).map(|_| rng.normal()).collect();
    let c: Vec<f64> = (0..n).map(|_| if kind == Kind::Degenerate { 0.0 } else { 0.3 * rng.normal() }).collect();
    let q = psd(&mut rng, n, 0.1, &spread_x);
    let r = psd(&mut rng, m, 0.5, &spread_u);
    let qn = psd(&mut rng, n, 1.0, &spread_x);
    let mut u_lo = vec![f64::NEG_INFINITY; m];
    let mut u_hi = vec![f64::INFINITY; m];
    for j in 0..m {
        match kind {
            Kind::Degenerate => u_hi[j] = 0.0,
            Kind::Infeasible => {
                u_hi[j] = 0.1;
                u_lo[j] = -0.1;
            }
            _ => {
                if rng.uniform() < 0.8 {
                    u_hi[j] = 0.2 + rng.uniform();
                }
                if rng.uniform() < 0.8 {
                    u_lo[j] = -0.2 - rng.uniform();
                }
            }
        }
    }
    let mut builder = Ocp::builder(n, m)
        .horizon(horizon)
        .dt(0.1)
        .rk4_substeps(1)
        .state_weight(&q)
        .input_weight(&r)
        .terminal_weight(&qn)
        .input_bounds(&u_lo, &u_hi);
    let mut x0: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
    match kind {
        Kind::Degenerate => x0.fill(0.0),
        Kind::Infeasible => {
            // |x_0| is 100 but every later state must be within 0.01 of zero.
            x0.iter_mut().for_each(|v| *v = 100.0);
            let (lo, hi) = (vec![-0.01; n], vec![0.01; n]);
            builder = builder.state_bounds(&lo, &hi);
        }
        _ => {
            if rng.uniform() < 0.5 {
                let lo: Vec<f64> = (0..n)
                    .map(|_| if rng.uniform() < 0.5 { -1.5 - rng.uniform() } else { f64::NEG_INFINITY })
                    .collect();
                let hi: Vec<f64> =
                    (0..n).map(|_| if rng.uniform() < 0.5 { 1.5 + rng.uniform() } else { f64::INFINITY }).collect();
                builder = builder.state_bounds(&lo, &hi);
                x0.iter_mut().for_each(|v| *v = v.clamp(-1.0, 1.0));
            }
        }
    }
    let ocp = builder.build().unwrap();
    let x_ref: Vec<f64> =
        (0..(horizon + 1) * n).map(|_| if kind == Kind::Degenerate { 0.0 } else { 0.5 * rng.normal() }).collect();
    let u_ref: Vec<f64> =
        (0..horizon * m).map(|_| if kind == Kind::Degenerate { 0.0 } else { 0.3 * rng.normal() }).collect();
    (ocp, Affine { n, m, f, g, c }, x0, x_ref, u_ref)
}

struct Outcome {
    status: SolverStatus,
    states: Vec<f64>,
    inputs: Vec<f64>,
    upper: Vec<f64>,
    lower: Vec<f64>,
    structured_fallbacks: u64,
    cost: f64,
}

fn solve(form: QpForm, ocp: &Ocp, model: &Affine, x0: &[f64], x_ref: &[f64], u_ref: &[f64]) -> Outcome {
    solve_to(QpSettings::accurate().tolerance, form, ocp, model, x0, x_ref, u_ref)
}

fn solve_to(
    tolerance: f64,
    form: QpForm,
    ocp: &Ocp,
    model: &Affine,
    x0: &[f64],
    x_ref: &[f64],
    u_ref: &[f64],
) -> Outcome {
    let qp = QpSettings { tolerance, max_iterations: 200, ..QpSettings::accurate() };
    let settings = RtiSettings { qp, qp_form: form, ..RtiSettings::default() };
    let mut solver = RtiSolver::new(ocp.clone(), model.clone(), settings).unwrap();
    assert_eq!(solver.qp_form(), form);
    solver.set_state_reference(x_ref).unwrap();
    solver.set_input_reference(u_ref).unwrap();
    solver.hold(x0, &vec![0.0; model.m]).unwrap();
    let mut u0 = vec![0.0; model.m];
    let report = solver.step(x0, &mut u0).unwrap();
    let len = solver.predicted_inputs().len();
    let (mut upper, mut lower) = (vec![0.0; len], vec![0.0; len]);
    if report.status.is_solved() {
        solver.input_bound_multipliers(&mut upper, &mut lower).unwrap();
    }
    Outcome {
        status: report.status,
        states: solver.predicted_states().to_vec(),
        inputs: solver.predicted_inputs().to_vec(),
        upper,
        lower,
        structured_fallbacks: solver.structured_fallbacks(),
        cost: report.cost,
    }
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

fn max_abs(a: &[f64]) -> f64 {
    a.iter().map(|v| v.abs()).fold(0.0, f64::max)
}

fn run(kind: Kind, seeds: std::ops::Range<u64>) {
    let (mut solved, mut failed, mut inaccurate_reference, mut fallbacks, mut only_structured) = (0, 0, 0, 0, 0);
    for seed in seeds {
        let (ocp, model, x0, x_ref, u_ref) = problem(seed, kind);
        let structured = solve(QpForm::Riccati, &ocp, &model, &x0, &x_ref, &u_ref);
        let reference = solve(QpForm::Sparse, &ocp, &model, &x0, &x_ref, &u_ref);
        let what = format!("{kind:?} seed {seed}: riccati {:?}, clarabel {:?}", structured.status, reference.status);
        let clarabel_numerical =
            matches!(reference.status, SolverStatus::Fallback(QpFailure::Numerical | QpFailure::MaxIterations));
        if structured.status.is_solved() && clarabel_numerical {
            // Clarabel broke down numerically (not an infeasibility verdict) where the
            // structured path did not: counted, no reference to compare with.
            only_structured += 1;
            continue;
        }
        assert_eq!(structured.status.is_solved(), reference.status.is_solved(), "{what}");
        if !reference.status.is_solved() {
            // The structured path must have given up and handed the problem to Clarabel.
            assert_eq!(structured.structured_fallbacks, 1, "{what}");
            failed += 1;
            continue;
        }
        if structured.structured_fallbacks > 0 {
            // Solved by the Clarabel fallback, i.e. by the reference itself at 1e-10: counted.
            fallbacks += 1;
            continue;
        }
        if kind == Kind::Degenerate {
            // The exact solution is zero, with the input bound active at a zero multiplier. An
            // interior-point method approaches such a point only as sqrt(mu), whatever the
            // solver: both must be within sqrt(tolerance) of it.
            let worst = max_abs(&structured.inputs).max(max_abs(&structured.states[model.n..]));
            let clarabel = max_abs(&reference.inputs).max(max_abs(&reference.states[model.n..]));
            assert!(worst <= 1e-6, "{what}: {worst:e} from the exact solution (clarabel {clarabel:e})");
            solved += 1;
            continue;
        }
        // Clarabel at 1e-10 leaves active inputs up to 1e-7 from the solution (its
        // complementarity is held only to the tolerance), so the plans are compared with
        // Clarabel solved to 1e-13, where it can.
        let reference = solve_to(1e-13, QpForm::Sparse, &ocp, &model, &x0, &x_ref, &u_ref);
        if reference.status != SolverStatus::Solved {
            // Clarabel itself is unsure of its answer: nothing to compare to 1e-8.
            inaccurate_reference += 1;
            continue;
        }
        let scale = 1.0 + max_abs(&reference.inputs).max(max_abs(&reference.states));
        let du = max_diff(&structured.inputs, &reference.inputs);
        let dx = max_diff(&structured.states, &reference.states);
        let dcost = (structured.cost - reference.cost).abs() / (1.0 + reference.cost.abs());
        assert!(dcost <= 1e-9, "{what}: plan costs differ by {dcost:e} (relative)");
        // Badly scaled problems are conditioned so that even Clarabel's own plans at 1e-10 and
        // 1e-13 differ by up to 1e-4 (seed 30088: 8.8e-5): their plans are compared to 1e-5, their
        // costs (above) to 1e-9 like every other problem's.
        let plan_tol = if kind == Kind::BadlyScaled { 1e-5 } else { 1e-8 };
        assert!(du <= plan_tol * scale && dx <= plan_tol * scale, "{what}: du {du:e}, dx {dx:e}, scale {scale:e}");
        let dual_scale = 1.0 + max_abs(&reference.upper).max(max_abs(&reference.lower));
        let dmu = max_diff(&structured.upper, &reference.upper).max(max_diff(&structured.lower, &reference.lower));
        let dual_tol = if kind == Kind::BadlyScaled { 1e-4 } else { 1e-6 };
        assert!(dmu <= dual_tol * dual_scale, "{what}: multipliers differ by {dmu:e} (scale {dual_scale:e})");
        solved += 1;
    }
    println!(
        "{kind:?}: {solved} solved by both, {failed} failed in both, {inaccurate_reference} where Clarabel cannot solve to 1e-13"
    );
    assert!(inaccurate_reference * 20 <= solved, "{kind:?}: too few problems where Clarabel is a reference");
    println!("{kind:?}: {only_structured} solved by the structured path where Clarabel failed numerically");
    assert!(only_structured * 100 <= solved, "{kind:?}: Clarabel failed on {only_structured} problems");
    println!("{kind:?}: the structured path handed {fallbacks} of {solved} solvable problems to Clarabel");
    // Since the centring step (issue 20) it hands none of the 2,796 solvable problems to
    // Clarabel on the AVX2 and baseline paths (before: 3 of 732 badly scaled, 3 of 129 wide, their
    // stationarity stalling above 1e-10 with the step stuck at the centrality safeguard). The
    // limit leaves room for rounding on other kernel paths: 1 in 500 of every kind.
    let allowed = 500;
    assert!(fallbacks * allowed <= solved, "{kind:?}: {fallbacks} fallbacks in {solved} problems");
}

#[test]
fn feasible_problems_agree_with_clarabel() {
    run(Kind::Feasible, 0..1500);
}

#[test]
fn infeasible_problems_fail_in_both() {
    run(Kind::Infeasible, 10_000..10_200);
}

#[test]
fn degenerate_problems_agree_with_clarabel() {
    run(Kind::Degenerate, 20_000..20_500);
}

#[test]
fn badly_scaled_problems_agree_with_clarabel() {
    run(Kind::BadlyScaled, 30_000..30_800);
}

#[test]
fn wide_problems_agree_with_clarabel() {
    run(Kind::Wide, 40_000..40_150);
}

#[test]
fn soft_boxes_and_path_constraints_stay_with_clarabel() {
    let soft = cartpole_ocp_builder()
        .soft_state_bounds(&[-1.0; 4], &[1.0; 4], metampc_mpc::SlackPenalty { linear: 10.0, quadratic: 1.0 })
        .build()
        .unwrap();
    let model = metampc_dynamics::CartPole::new(metampc_dynamics::CartPoleParams::default()).unwrap();
    let auto = RtiSolver::new(soft.clone(), model.clone(), RtiSettings::default()).unwrap();
    assert_ne!(auto.qp_form(), QpForm::Riccati);
    let forced = RtiSettings { qp_form: QpForm::Riccati, ..RtiSettings::default() };
    assert!(RtiSolver::new(soft, model.clone(), forced).is_err());
    let boxes = RtiSolver::new(cartpole_ocp(), model, RtiSettings::default()).unwrap();
    assert_eq!(boxes.qp_form(), QpForm::Riccati);
}
