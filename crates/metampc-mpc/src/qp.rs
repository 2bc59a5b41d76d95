//! What the QP forms share: which form poses a problem ([`QpForm`] and its resolution), their
//! settings, the linearization they are built from, the outcome of a solve ([`QpFailure`],
//! [`QpLimit`]), and the [`QpBackend`] interface the RTI solver drives them through.
//!
//! A backend poses the QP of one Gauss-Newton SQP iteration for the steps
//! `dx_k = x_k - xb_k`, `du_k = u_k - ub_k` around the guess `(xb, ub)`. `build` runs in
//! `prepare()`, before the state is measured, and does everything that does not depend on it;
//! `solve(dx0)` runs in `feedback()` with `dx_0 = x(t) - xb_0` and only embeds that and solves.
//! The forms differ in what they keep as variables: the condensed QP (`condensed.rs`) only the
//! inputs, the sparse QP (`sparse.rs`) every stage's states and inputs; the structured path
//! (`riccati.rs`) poses the sparse QP of box-constrained problems and solves it by a Riccati
//! interior-point method instead of Clarabel.
//!
//! Deadlines. `solve` takes the caller's deadline (the step budget of the RTI solver) and ends
//! by the earlier of it and `time_limit` after its own start, whichever backend runs, and
//! also when the structured path hands its QP to Clarabel: the hand-off inherits the deadline
//! rather than starting a clock of its own. Each backend reads the clock once per
//! interior-point iteration, so it ends at most one iteration (and, for Clarabel, its
//! initial KKT solve) after the deadline. Clarabel reads it through its termination
//! callback; its own `time_limit`, measured from its own start, is left infinite.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolution, DefaultSolver, IPSolver, SolverStatus as ClarabelStatus, SupportedConeT,
};
use metampc_core::{Deadline, InvalidSetting};

use crate::error::{MpcError, Result};
use crate::ocp::Ocp;

/// `f64::INFINITY` ("no limit") as `null`, which JSON can hold where it cannot hold infinity.
#[cfg(feature = "serde")]
pub(crate) mod infinite_as_null {
    pub fn serialize<S: serde::Serializer>(value: &f64, s: S) -> Result<S::Ok, S::Error> {
        if value.is_finite() { s.serialize_f64(*value) } else { s.serialize_none() }
    }
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::INFINITY))
    }
}

/// How the QP of an SQP iteration is posed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum QpForm {
    /// [`QpForm::Riccati`] when the problem has only input and hard state boxes; otherwise the
    /// Clarabel form with the smaller estimated KKT factorization cost: condensed when
    /// `(N m)^3 <= N (2 n + m)^3`, sparse otherwise. At the paper's sizes this picks condensed
    /// for the cart-pole (`N m = 20`) and sparse for the quadrotor (`N m = 40`), whose unscaled
    /// dense condensed Hessian is fragile with a learned model far from the data (why, with the
    /// measurements: docs/decisions.md, "The QP form").
    #[default]
    Auto,
    /// States eliminated: `N m` input variables and a dense Hessian; the KKT system is small
    /// but its dense block factorizes in `(N m)^3 / 3`.
    Condensed,
    /// States and inputs as variables, dynamics as equality rows: a banded KKT system whose
    /// factorization grows as `N (2 n + m)^3 / 3` (long horizons, many inputs).
    Sparse,
    /// The sparse QP solved by a Riccati-recursion interior-point method (HPIPM's algorithm),
    /// `O(N (n + m)^3)` per iteration without sparse bookkeeping; steps it cannot solve go to
    /// Clarabel's sparse QP. Only for problems whose constraints are input and hard state
    /// boxes (no soft box, no path constraints); [`QpForm::Auto`] picks it for all of those.
    Riccati,
}

impl QpForm {
    /// The concrete form for `ocp` with `path_dim` user path constraints.
    pub fn resolve_for(self, ocp: &Ocp, path_dim: usize) -> QpForm {
        match self {
            QpForm::Auto if structured_supports(ocp, path_dim) => QpForm::Riccati,
            other => other.resolve(ocp.n, ocp.m, ocp.horizon),
        }
    }

    /// The concrete Clarabel form for a problem of `n` states, `m` inputs and `horizon`
    /// intervals ([`QpForm::Auto`] by factorization cost alone; see [`QpForm::resolve_for`]).
    pub fn resolve(self, n: usize, m: usize, horizon: usize) -> QpForm {
        match self {
            QpForm::Auto => {
                let condensed = ((horizon * m) as f64).powi(3);
                let sparse = horizon as f64 * ((2 * n + m) as f64).powi(3);
                if condensed <= sparse { QpForm::Condensed } else { QpForm::Sparse }
            }
            other => other,
        }
    }
}

/// Why a QP did not give a usable step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum QpFailure {
    /// The linearized constraints have no solution.
    PrimalInfeasible,
    /// The QP is unbounded below.
    DualInfeasible,
    /// The interior-point iteration limit was reached.
    MaxIterations,
    /// The time limit was reached.
    MaxTime,
    /// Clarabel stopped on a numerical error or lack of progress.
    Numerical,
    /// The structured path's Riccati factorization met a matrix that is not numerically
    /// positive definite.
    NotPositiveDefinite,
    /// The step contained a NaN or infinity.
    NonFiniteStep,
    /// The linearization (dynamics or constraints) failed, so there was no QP to solve.
    LinearizationFailed,
    /// `feedback` was called without a successful `prepare`.
    NotPrepared,
}
/// The limit that stopped a QP early ([`SolverStatus::Acceptable`](crate::SolverStatus::Acceptable)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum QpLimit {
    /// [`QpSettings::max_iterations`](crate::QpSettings::max_iterations).
    Iterations,
    /// [`QpSettings::time_limit`](crate::QpSettings::time_limit).
    Time,
}

/// The largest state or input dimension the structured path's stage kernels take.
pub(crate) const STRUCTURED_MAX_WIDTH: usize = 32;

/// Whether the structured path (Riccati IPM) can pose `ocp` with `path_dim` user constraints:
/// input and hard state boxes only, and stages within its kernels' widths.
pub(crate) fn structured_supports(ocp: &Ocp, path_dim: usize) -> bool {
    ocp.soft_box.is_none() && path_dim == 0 && ocp.n.max(ocp.m) <= STRUCTURED_MAX_WIDTH
}

/// Settings of the QP solver, read by every backend.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct QpSettings {
    /// Feasibility and duality-gap tolerance (absolute and relative).
    pub tolerance: f64,
    /// Interior-point iteration limit.
    pub max_iterations: u32,
    /// Time limit of one QP solve in seconds (`f64::INFINITY` for none).
    #[cfg_attr(feature = "serde", serde(with = "infinite_as_null"))]
    pub time_limit: f64,
    /// What only Clarabel reads.
    pub clarabel: ClarabelSettings,
}

/// The QP settings only Clarabel reads: its sparse and condensed forms, and the Riccati path's
/// hand-off to it. The Riccati method itself neither refines nor scales.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ClarabelSettings {
    /// Iterative refinement of the KKT solves (more accurate, slower).
    pub iterative_refinement: bool,
    /// Ruiz equilibration of the QP data (off by default). Clarabel computes the scaling once,
    /// from the first QP, and keeps it across the in-place updates, where it goes stale and
    /// costs interior-point iterations; the solution then also depends on the first QP the
    /// solver saw. Off, the condensed form of a badly scaled problem can fail numerically, which
    /// is why [`QpForm::Auto`](crate::QpForm::Auto) poses the quadrotor sparse. Fixed once the
    /// solver is built. Measurements: docs/decisions.md, "No equilibration by default".
    pub equilibrate: bool,
}

impl QpSettings {
    /// Tuned for real-time iteration: tolerance 1e-5, no iterative refinement. (The RTI step is
    /// itself inexact; tighter QPs cost iterations without changing the closed loop.)
    pub fn real_time() -> Self {
        Self {
            tolerance: 1e-5,
            max_iterations: 50,
            time_limit: f64::INFINITY,
            clarabel: ClarabelSettings { iterative_refinement: false, equilibrate: false },
        }
    }
    /// For offline SQP to convergence: tolerance 1e-10 with iterative refinement (unscaled like
    /// [`QpSettings::real_time`], so one solver can switch between the two).
    pub fn accurate() -> Self {
        Self {
            tolerance: 1e-10,
            max_iterations: 100,
            time_limit: f64::INFINITY,
            clarabel: ClarabelSettings { iterative_refinement: true, equilibrate: false },
        }
    }
    /// Checks every setting.
    pub fn validate(&self) -> Result<()> {
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(MpcError::from(InvalidSetting::new(
                "qp tolerance",
                format!("{} must be in (0, 1)", self.tolerance),
            )));
        }
        if self.max_iterations == 0 {
            return Err(MpcError::from(InvalidSetting::new("qp max_iterations", "must be at least 1")));
        }
        if !(self.time_limit > 0.0) {
            return Err(MpcError::from(InvalidSetting::new("qp time_limit", "must be positive")));
        }
        Ok(())
    }
    /// The rule for settings fixed once a Clarabel solver is built: `next` may take the place of
    /// `self` in the same solver only if it keeps equilibration as it is (Clarabel computes its
    /// scaling when it is built). `why` is the error's message.
    pub(crate) fn check_same_fixed(&self, next: &QpSettings, why: &str) -> Result<()> {
        if next.clarabel.equilibrate != self.clarabel.equilibrate {
            return Err(MpcError::from(InvalidSetting::new("qp equilibrate", why)));
        }
        Ok(())
    }
    /// The deadline of a solve starting now under these settings, given the caller's.
    pub(crate) fn deadline(&self, caller: Deadline) -> Deadline {
        Deadline::after(self.time_limit).min(caller)
    }

    pub(crate) fn clarabel(&self) -> DefaultSettings<f64> {
        DefaultSettings::<f64> {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            max_iter: self.max_iterations,
            // The deadline is the termination callback's (module docs, "Deadlines").
            time_limit: f64::INFINITY,
            tol_gap_abs: self.tolerance,
            tol_gap_rel: self.tolerance,
            tol_feas: self.tolerance,
            tol_ktratio: self.tolerance.min(1e-6),
            tol_infeas_abs: self.tolerance,
            tol_infeas_rel: self.tolerance,
            iterative_refinement_enable: self.clarabel.iterative_refinement,
            equilibrate_enable: self.clarabel.equilibrate,
            ..DefaultSettings::default()
        }
    }
}

/// The linearization that the QP is built from (owned by the solver).
pub(crate) struct Linearization<'a> {
    pub a: &'a [f64],
    pub b: &'a [f64],
    pub defects: &'a [f64],
    pub xb: &'a [f64],
    pub ub: &'a [f64],
    pub x_ref: &'a [f64],
    pub u_ref: &'a [f64],
    /// Path constraints at each stage: values (`N x nc`), `dg/dx` (`N x nc x n`), `dg/du`.
    pub g: &'a [f64],
    pub gx: &'a [f64],
    pub gu: &'a [f64],
}

/// The outcome of one QP solve.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct QpOutcome {
    pub failure: Option<QpFailure>,
    /// The residuals of the iterate the step used (none without one).
    pub residuals: Option<QpResiduals>,
    pub inaccurate: bool,
    /// A limit stopped the solve at a usable iterate (the step is taken).
    pub at_limit: Option<QpLimit>,
    /// Why the structured path handed this QP to Clarabel, if it did.
    pub structured_failure: Option<QpFailure>,
    pub iterations: u32,
}

impl QpOutcome {
    pub(crate) fn failed(failure: QpFailure, iterations: u32) -> Self {
        Self { failure: Some(failure), iterations, ..Self::default() }
    }
}

/// The residuals of the QP iterate a step used, as its backend's stopping test measured them:
/// each relative to the size of the terms it compares, so that they read against
/// [`QpSettings::tolerance`] (and 100 times it for an acceptable iterate) on every backend.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct QpResiduals {
    /// Primal infeasibility: the dynamics and the bounds (Riccati path), or Clarabel's relative
    /// primal residual.
    pub primal: f64,
    /// Dual infeasibility (stationarity of the Lagrangian).
    pub dual: f64,
    /// Complementarity: the mean `s lambda` over the cost's scale (Riccati path), or Clarabel's
    /// duality gap (the smaller of its absolute and relative measures, as its test takes them).
    pub gap: f64,
}

/// An iterate stopped by a limit is used when its relative residuals are within this factor
/// of the tolerance (IPOPT's `acceptable_tol` is 100 times its `tol`, too).
pub(crate) const ACCEPTABLE_FACTOR: f64 = 100.0;

/// Clarabel's "almost solved" tolerances (`reduced_tol_*`): absolute gap, relative gap,
/// feasibility.
#[derive(Clone, Copy, Debug)]
struct AlmostTolerances {
    gap_abs: f64,
    gap_rel: f64,
    feas: f64,
}

impl AlmostTolerances {
    fn of(settings: &DefaultSettings<f64>) -> Self {
        Self {
            gap_abs: settings.reduced_tol_gap_abs,
            gap_rel: settings.reduced_tol_gap_rel,
            feas: settings.reduced_tol_feas,
        }
    }
}

/// Maps Clarabel's status onto [`QpFailure`] and copies a usable solution into `z` and `duals`.
fn clarabel_outcome(
    sol: &DefaultSolution<f64>,
    (gap_abs, gap_rel): (f64, f64),
    tolerance: f64,
    almost: AlmostTolerances,
    z: &mut [f64],
    duals: &mut [f64],
) -> QpOutcome {
    // At a limit, Clarabel's last iterate is used when its relative primal and dual residuals
    // and its relative duality gap are within the acceptable tolerance.
    let loose = ACCEPTABLE_FACTOR * tolerance;
    let acceptable = sol.r_prim <= loose && sol.r_dual <= loose && gap_rel <= loose;
    let mut at_limit = None;
    let (mut failure, inaccurate) = match sol.status {
        ClarabelStatus::Solved => (None, false),
        ClarabelStatus::AlmostSolved => (None, true),
        ClarabelStatus::MaxIterations if acceptable => {
            at_limit = Some(QpLimit::Iterations);
            (None, false)
        }
        ClarabelStatus::CallbackTerminated => {
            // The deadline's callback (the only one). Clarabel asks it before its own
            // convergence test and looks for "almost" convergence only after its own MaxTime,
            // so both are done here, in the order its MaxTime would take them.
            let within = |abs: f64, rel: f64, feas: f64| {
                (gap_abs <= abs || gap_rel <= rel) && sol.r_prim <= feas && sol.r_dual <= feas
            };
            if within(tolerance, tolerance, tolerance) {
                (None, false)
            } else if within(almost.gap_abs, almost.gap_rel, almost.feas) {
                (None, true)
            } else if acceptable {
                at_limit = Some(QpLimit::Time);
                (None, false)
            } else {
                (Some(QpFailure::MaxTime), false)
            }
        }
        ClarabelStatus::MaxTime if acceptable => {
            at_limit = Some(QpLimit::Time);
            (None, false)
        }
        ClarabelStatus::PrimalInfeasible | ClarabelStatus::AlmostPrimalInfeasible => {
            (Some(QpFailure::PrimalInfeasible), false)
        }
        ClarabelStatus::DualInfeasible | ClarabelStatus::AlmostDualInfeasible => {
            (Some(QpFailure::DualInfeasible), false)
        }
        ClarabelStatus::MaxIterations => (Some(QpFailure::MaxIterations), false),
        ClarabelStatus::MaxTime => (Some(QpFailure::MaxTime), false),
        _ => (Some(QpFailure::Numerical), false),
    };
    if failure.is_none() {
        if sol.x.iter().chain(&sol.z).all(|v| v.is_finite()) {
            z.copy_from_slice(&sol.x);
            duals.copy_from_slice(&sol.z);
        } else {
            failure = Some(QpFailure::NonFiniteStep);
            at_limit = None;
        }
    }
    // Clarabel's gap test passes when either measure is within the tolerance: report the smaller.
    let gap = gap_abs.min(gap_rel);
    let residuals = failure.is_none().then_some(QpResiduals { primal: sol.r_prim, dual: sol.r_dual, gap });
    QpOutcome { failure, residuals, inaccurate, at_limit, structured_failure: None, iterations: sol.iterations }
}

/// One form of the QP of a Gauss-Newton SQP iteration, as the RTI solver drives it. Every
/// buffer is allocated at construction; no method allocates.
pub(crate) trait QpBackend: Send {
    /// Which form this is.
    fn form(&self) -> QpForm;
    /// Writes everything that does not depend on the measured state (called in `prepare()`).
    fn build(&mut self, ocp: &Ocp, lin: &Linearization<'_>) -> Result<()>;
    /// Embeds the initial-state step `dx0` and solves by `deadline` and the time limit (module
    /// docs, "Deadlines"; `ocp` and `lin` are those of the last `build`, for a backend that
    /// falls back to another form).
    fn solve(&mut self, ocp: &Ocp, lin: &Linearization<'_>, dx0: &[f64], deadline: Deadline) -> QpOutcome;
    /// The full step of the last successful solve: states `(N + 1) x n`, inputs `N x m`, slacks.
    fn step(&self, lin: &Linearization<'_>, dx0: &[f64], dx: &mut [f64], du: &mut [f64], slacks: &mut [f64]);
    /// The current settings.
    fn settings(&self) -> QpSettings;
    /// Replaces the settings (the offline SQP wants tighter tolerances).
    fn set_settings(&mut self, settings: QpSettings) -> Result<()>;
    /// Number of slack variables.
    fn num_slacks(&self) -> usize;
    /// State components that have a soft bound.
    fn soft_components(&self) -> &[usize];
    /// Calls `f` with every input or hard state bound row of the QP and its dual in the last
    /// solution (rows of infinite bounds do not exist).
    fn bound_duals(&self, f: &mut dyn FnMut(BoundRow, f64));
    /// Steps the structured path handed to its Clarabel fallback so far.
    fn structured_fallbacks(&self) -> u64 {
        0
    }
}

/// A box-bound row of the QP: which bound, at which stage `k`, on which component.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum BoundRow {
    InputUpper { k: usize, j: usize },
    InputLower { k: usize, j: usize },
    StateUpper { k: usize, i: usize },
    StateLower { k: usize, i: usize },
}

impl BoundRow {
    /// The finite hard bounds of `ocp`, in the order every QP form lays out their rows: the
    /// input bounds of stages `0..N` (upper before lower), then the state bounds of stages
    /// `1..=N` (the initial state is fixed).
    pub(crate) fn all(ocp: &Ocp) -> impl Iterator<Item = BoundRow> + '_ {
        let (n, m, horizon) = (ocp.n, ocp.m, ocp.horizon);
        let inputs = (0..horizon).flat_map(move |k| {
            (0..m).flat_map(move |j| {
                let upper = ocp.u_max[j].is_finite().then_some(BoundRow::InputUpper { k, j });
                let lower = ocp.u_min[j].is_finite().then_some(BoundRow::InputLower { k, j });
                upper.into_iter().chain(lower)
            })
        });
        let states = ocp.state_box.iter().flat_map(move |bx| {
            (1..=horizon).flat_map(move |k| {
                (0..n).flat_map(move |i| {
                    let upper = bx.upper[i].is_finite().then_some(BoundRow::StateUpper { k, i });
                    let lower = bx.lower[i].is_finite().then_some(BoundRow::StateLower { k, i });
                    upper.into_iter().chain(lower)
                })
            })
        });
        inputs.chain(states)
    }

    /// The row's right-hand side at the linearization point: the distance from the guess to
    /// the bound, so that the row reads `+-step <= rhs`.
    pub(crate) fn rhs(self, ocp: &Ocp, lin: &Linearization<'_>) -> f64 {
        let (n, m) = (ocp.n, ocp.m);
        let state =
            |bound: fn(&crate::ocp::StateBox) -> &[f64], i: usize| ocp.state_box.as_ref().map_or(0.0, |b| bound(b)[i]);
        match self {
            BoundRow::InputUpper { k, j } => ocp.u_max[j] - lin.ub[k * m + j],
            BoundRow::InputLower { k, j } => lin.ub[k * m + j] - ocp.u_min[j],
            BoundRow::StateUpper { k, i } => state(|b| &b.upper, i) - lin.xb[k * n + i],
            BoundRow::StateLower { k, i } => lin.xb[k * n + i] - state(|b| &b.lower, i),
        }
    }
}

/// One QP in Clarabel's form, `min 1/2 z^T P z + q^T z` s.t. `A z + s = b`, `s` in `cones`,
/// with the sparsity patterns fixed at construction (explicit zeros kept), the solver built from
/// the first real data (so that any equilibration is computed from it) and updated in place
/// afterwards, and the last usable solution. Both QP forms own one.
pub(crate) struct ClarabelQp {
    pub p: CscMatrix<f64>,
    pub q: Vec<f64>,
    pub a: CscMatrix<f64>,
    pub b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    solver: Option<DefaultSolver<f64>>,
    settings: QpSettings,
    /// The current solve's deadline in nanoseconds after `epoch` (`u64::MAX`: none), read by
    /// the termination callback.
    deadline_ns: Arc<AtomicU64>,
    epoch: Instant,
    almost: AlmostTolerances,
    /// Primal solution and row duals of the last successful solve.
    pub z: Vec<f64>,
    pub duals: Vec<f64>,
}

impl ClarabelQp {
    /// The patterns `p` and `a` (values to be written), zero vectors, no solver yet.
    pub fn new(p: CscMatrix<f64>, a: CscMatrix<f64>, cones: Vec<SupportedConeT<f64>>, settings: QpSettings) -> Self {
        let (nz, rows) = (p.n, a.m);
        Self {
            p,
            q: vec![0.0; nz],
            a,
            b: vec![0.0; rows],
            cones,
            solver: None,
            settings,
            deadline_ns: Arc::new(AtomicU64::new(u64::MAX)),
            epoch: Instant::now(),
            almost: AlmostTolerances::of(&settings.clarabel()),
            z: vec![0.0; nz],
            duals: vec![0.0; rows],
        }
    }

    /// Whether the solver exists (after the first [`ClarabelQp::load`]).
    pub fn is_built(&self) -> bool {
        self.solver.is_some()
    }

    /// Builds the solver from the current data on the first call; afterwards overwrites `P`, `A`
    /// and, with `with_q`, `q` in place.
    pub fn load(&mut self, with_q: bool) -> Result<()> {
        let setup = |e: &dyn std::fmt::Display| MpcError::QpSetup(e.to_string());
        match &mut self.solver {
            Some(s) => {
                s.update_P(&self.p.nzval).map_err(|e| setup(&e))?;
                s.update_A(&self.a.nzval).map_err(|e| setup(&e))?;
                if with_q {
                    s.update_q(&self.q).map_err(|e| setup(&e))?;
                }
            }
            None => {
                let mut solver =
                    DefaultSolver::new(&self.p, &self.q, &self.a, &self.b, &self.cones, self.settings.clarabel())
                        .map_err(|e| setup(&e))?;
                let (deadline_ns, epoch) = (Arc::clone(&self.deadline_ns), self.epoch);
                solver.set_termination_callback(move |_| {
                    let ns = deadline_ns.load(Ordering::Relaxed);
                    ns != u64::MAX && epoch.elapsed().as_nanos() >= u128::from(ns)
                });
                self.solver = Some(solver);
            }
        }
        Ok(())
    }

    /// Writes `b` (and, with `with_q`, `q`) into the solver and solves by `deadline` and the
    /// time limit; a usable solution is copied into `z` and `duals`.
    pub fn solve(&mut self, with_q: bool, deadline: Deadline) -> QpOutcome {
        let fail = |failure| QpOutcome::failed(failure, 0);
        let Some(solver) = self.solver.as_mut() else {
            return fail(QpFailure::NotPrepared);
        };
        let ns = match self.settings.deadline(deadline).0 {
            Some(d) => u64::try_from(d.saturating_duration_since(self.epoch).as_nanos()).unwrap_or(u64::MAX - 1),
            None => u64::MAX,
        };
        self.deadline_ns.store(ns, Ordering::Relaxed);
        if (with_q && solver.update_q(&self.q).is_err()) || solver.update_b(&self.b).is_err() {
            return fail(QpFailure::Numerical);
        }
        solver.solve();
        let gaps = (solver.info.gap_abs, solver.info.gap_rel);
        clarabel_outcome(&solver.solution, gaps, self.settings.tolerance, self.almost, &mut self.z, &mut self.duals)
    }

    /// The current settings.
    pub fn settings(&self) -> QpSettings {
        self.settings
    }

    /// Checks and applies new settings; equilibration cannot change once Clarabel has computed
    /// its scaling.
    pub fn set_settings(&mut self, settings: QpSettings) -> Result<()> {
        settings.validate()?;
        if let Some(solver) = self.solver.as_mut() {
            self.settings.check_same_fixed(&settings, "cannot change once the QP solver is built")?;
            solver.update_settings(settings.clarabel()).map_err(|e| MpcError::QpSetup(e.to_string()))?;
        }
        self.settings = settings;
        Ok(())
    }
}
