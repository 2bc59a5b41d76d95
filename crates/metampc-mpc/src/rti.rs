//! Real-time iteration: one Gauss-Newton SQP step per control step, split acados-style into
//! `prepare()` (shift the previous solution, linearize along it, condense, fill the QP) and
//! `feedback(x0)` (embed the measured state, solve the QP, return `u0`), so that the expensive
//! part runs before the measurement arrives. [`RtiSolver::solve`] iterates the same step to
//! convergence for offline use.
//!
//! An episode starts from the plan of [`InitialPlan`] (by default the measured state at every
//! stage). Warm start shifts the previous primal solution by one stage (`xb_k = x_{k+1}`,
//! `ub_k = u_{k+1}`) and repeats the last stage. When a QP fails, the plan returned is that
//! shifted previous plan with its inputs clamped to the box, and the status says why: a
//! controller always gets a finite input.
//!
//! Step budget. [`RtiSettings::step_budget`] bounds the compute of one control step: the
//! linearization and the QP of `prepare()` plus `feedback()` (the time between the two, while
//! the caller waits for the measurement, does not count). The linearization asks the clock
//! before every RK stage and stops at the deadline; the QP gets what is left as its deadline
//! (`qp.rs`, "Deadlines"), and so does the retry from a held plan. A step whose linearization
//! did not finish, or whose QP was not usable at the deadline, returns the fallback plan
//! with [`QpFailure::MaxTime`]; a QP stopped at a usable iterate returns it with
//! [`SolverStatus::Acceptable`]. Either way [`StepReport::out_of_budget`] says the budget
//! ran out. A step ends at most one batched RK stage or one QP iteration after its deadline;
//! `tests/deadline.rs` measures that margin on every QP form. [`RtiSolver::step_by`] takes an
//! absolute deadline instead, for a caller that spends part of its step elsewhere (the
//! adaptive controller retrying on the nominal model within the same budget).

use std::time::Instant;

use metampc_core::interrupt::Never;
use metampc_core::{Deadline, Interrupt, InvalidSetting};
use metampc_dynamics::{Dynamics, DynamicsError, Rk4};

use crate::condensed::CondensedQp;
use crate::error::{MpcError, Result, check_finite, check_len};
use crate::ocp::{Ocp, PathConstraint};
use crate::qp::{BoundRow, Linearization, QpBackend, QpFailure, QpForm, QpOutcome, QpSettings, structured_supports};
use crate::report::{SolverStatus, SqpReport, SqpStatus, StepReport, Timings, step_status};
use crate::riccati::RiccatiQp;
use crate::snapshot::QpSnapshot;
use crate::sparse::SparseQp;

/// How the next linearization point is obtained from the last solution.
///
/// Both are sound once the initial plan is ([`InitialPlan::Hold`]). Shift suits a receding
/// horizon and is the default; keep is what acados does, and it can hide a bad initial plan
/// that shift would carry forward (why the default is shift, with the measurements:
/// docs/decisions.md, "The initial plan").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum WarmStart {
    /// Shift by one stage, repeating the last: the plan of the previous step, moved to the
    /// current time. Right for a receding horizon whose references and model change little
    /// per step (the default).
    #[default]
    Shift,
    /// Keep the solution as it is: the previous plan without moving it in time. Right when
    /// iterating RTI on a fixed problem (one state, several iterations), and acados' choice.
    Keep,
}

/// How [`RtiSolver::initialize`] builds the first plan of an episode.
///
/// The first real-time iteration linearizes along this plan, and the warm start carries its
/// outcome from step to step, so a plan far from any sensible motion can settle the controller
/// in a bad local solution. The rollout of an unadapted learned model can be such a plan (its
/// predictions far from the data are arbitrary); holding the measured state needs nothing of
/// the model, which is why it is the default (the failure it avoids, measured:
/// docs/decisions.md, "The initial plan").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum InitialPlan {
    /// Every state of the plan is the measured `x0`, every input the guess `u` (what acados
    /// does at creation). Needs nothing of the model, so a wrong model cannot spoil it.
    #[default]
    Hold,
    /// The model simulated from `x0` under the constant input `u`: dynamically consistent, and
    /// right when the model is trusted over the whole horizon.
    Rollout,
    /// The plan set by [`RtiSolver::set_initial_guess`] (zeros at construction), whatever `x0`
    /// and `u` are: acados' iterate when a solver is created, every node at the model's
    /// `x_start` with `u = 0` (the authors' preset).
    Guess,
}

/// The linearization of the last `prepare()` as the QP sees it: a macro rather than a method so
/// that it borrows only the fields it names (the step writes into others meanwhile).
macro_rules! linearization {
    ($solver:expr) => {
        Linearization {
            a: &$solver.a,
            b: &$solver.b,
            defects: &$solver.defects,
            xb: &$solver.xb,
            ub: &$solver.ub,
            x_ref: &$solver.x_ref,
            u_ref: &$solver.u_ref,
            g: &$solver.g,
            gx: &$solver.gx,
            gu: &$solver.gu,
        }
    };
}

/// Settings of [`RtiSolver`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RtiSettings {
    /// QP settings of real-time iterations.
    pub qp: QpSettings,
    /// QP settings of [`RtiSolver::solve`].
    pub offline_qp: QpSettings,
    /// Warm-start policy between control steps.
    pub warm_start: WarmStart,
    /// How [`RtiSolver::initialize`] builds the first plan of an episode.
    #[cfg_attr(feature = "serde", serde(default))]
    pub initial_plan: InitialPlan,
    /// Sparse or condensed QP.
    pub qp_form: QpForm,
    /// Convergence tolerance of [`RtiSolver::solve`] on the step `max(|dx|, |du|)`.
    pub sqp_tolerance: f64,
    /// Iteration limit of [`RtiSolver::solve`].
    pub sqp_max_iterations: usize,
    /// Compute budget of one control step in seconds, linearization plus QP (module docs,
    /// "Step budget"; `f64::INFINITY`, the default, for none). Not used by
    /// [`RtiSolver::solve`], whose QPs have `offline_qp.time_limit`.
    #[cfg_attr(feature = "serde", serde(default = "no_budget", with = "crate::qp::infinite_as_null"))]
    pub step_budget: f64,
}

#[cfg(feature = "serde")]
fn no_budget() -> f64 {
    f64::INFINITY
}

impl Default for RtiSettings {
    fn default() -> Self {
        Self {
            qp: QpSettings::real_time(),
            offline_qp: QpSettings::accurate(),
            warm_start: WarmStart::Shift,
            initial_plan: InitialPlan::Hold,
            qp_form: QpForm::Auto,
            sqp_tolerance: 1e-9,
            sqp_max_iterations: 50,
            step_budget: f64::INFINITY,
        }
    }
}

impl RtiSettings {
    /// Checks every setting (also done by [`RtiSolver::new`]).
    pub fn validate(&self) -> Result<()> {
        self.qp.validate()?;
        self.offline_qp.validate()?;
        // One solver serves both.
        self.qp.check_same_fixed(&self.offline_qp, "qp and offline_qp must agree (one Clarabel solver serves both)")?;
        if !(self.sqp_tolerance.is_finite() && self.sqp_tolerance > 0.0) {
            return Err(MpcError::from(InvalidSetting::new("sqp_tolerance", "must be positive")));
        }
        if self.sqp_max_iterations == 0 {
            return Err(MpcError::from(InvalidSetting::new("sqp_max_iterations", "must be at least 1")));
        }
        if !(self.step_budget > 0.0) {
            return Err(MpcError::from(InvalidSetting::new(
                "step_budget",
                format!("{} must be positive (infinite for none)", self.step_budget),
            )));
        }
        Ok(())
    }
}

/// The RTI solver over dynamics `D` (see the module docs). Construction allocates everything;
/// no control step allocates.
pub struct RtiSolver<D: Dynamics> {
    ocp: Ocp,
    settings: RtiSettings,
    dynamics: D,
    constraint: Option<Box<dyn PathConstraint>>,
    rk4: Rk4,
    xb: Vec<f64>,
    ub: Vec<f64>,
    xs: Vec<f64>,
    us: Vec<f64>,
    slacks: Vec<f64>,
    x_ref: Vec<f64>,
    u_ref: Vec<f64>,
    phi: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    defects: Vec<f64>,
    g: Vec<f64>,
    gx: Vec<f64>,
    gu: Vec<f64>,
    qp: Box<dyn QpBackend>,
    dx0: Vec<f64>,
    dx: Vec<f64>,
    du: Vec<f64>,
    prepared: bool,
    prepare_failed: bool,
    /// The last linearization stopped at the step budget's deadline.
    prepare_out_of_time: bool,
    /// Whether the current linearization point is a held plan (`x0` at every stage) that no QP
    /// solution has moved yet: a failed QP is then not retried from a held plan.
    plan_held: bool,
    /// The input a retry holds (`m`), and the fallback plan kept while it runs, so that it
    /// does not allocate.
    u_hold: Vec<f64>,
    xs_failed: Vec<f64>,
    us_failed: Vec<f64>,
    has_solution: bool,
    prepare_timings: Timings,
    last: Option<StepReport>,
}

impl<D: Dynamics> RtiSolver<D> {
    /// A solver for `ocp` over `dynamics`.
    pub fn new(ocp: Ocp, dynamics: D, settings: RtiSettings) -> Result<Self> {
        Self::build(ocp, dynamics, None, settings)
    }

    /// A solver with user path constraints `g(x, u) <= 0` on stages `0..N`.
    pub fn with_constraint(
        ocp: Ocp,
        dynamics: D,
        constraint: Box<dyn PathConstraint>,
        settings: RtiSettings,
    ) -> Result<Self> {
        Self::build(ocp, dynamics, Some(constraint), settings)
    }

    fn build(
        ocp: Ocp,
        mut dynamics: D,
        constraint: Option<Box<dyn PathConstraint>>,
        settings: RtiSettings,
    ) -> Result<Self> {
        settings.validate()?;
        let (n, m, horizon) = (ocp.n, ocp.m, ocp.horizon);
        if dynamics.state_dim() != n || dynamics.input_dim() != m {
            return Err(MpcError::from(InvalidSetting::new(
                "dynamics",
                format!(
                    "the dynamics have (n, m) = ({}, {}), the problem ({n}, {m})",
                    dynamics.state_dim(),
                    dynamics.input_dim()
                ),
            )));
        }
        dynamics.reserve_batch(horizon);
        let nc = metampc_core::limits::dim("path constraint dim", constraint.as_ref().map_or(0, |c| c.dim()))?;
        let qp: Box<dyn QpBackend> = match settings.qp_form.resolve_for(&ocp, nc) {
            QpForm::Riccati if !structured_supports(&ocp, nc) => {
                return Err(MpcError::from(InvalidSetting::new(
                    "qp_form",
                    "the Riccati form takes only input and hard state boxes (this problem has a soft box or path constraints)",
                )));
            }
            QpForm::Riccati => Box::new(RiccatiQp::new(&ocp, settings.qp)?),
            QpForm::Sparse => Box::new(SparseQp::new(&ocp, nc, settings.qp)?),
            _ => Box::new(CondensedQp::new(&ocp, nc, settings.qp)?),
        };
        let ns = qp.num_slacks();
        let mut ub = vec![0.0; horizon * m];
        for k in 0..horizon {
            ocp.clamp_input(&mut ub[k * m..(k + 1) * m]);
        }
        Ok(Self {
            rk4: Rk4::new(n, m, ocp.rk4_substeps, horizon)?,
            xb: vec![0.0; (horizon + 1) * n],
            us: ub.clone(),
            ub,
            xs: vec![0.0; (horizon + 1) * n],
            slacks: vec![0.0; ns],
            x_ref: vec![0.0; (horizon + 1) * n],
            u_ref: vec![0.0; horizon * m],
            phi: vec![0.0; horizon * n],
            a: vec![0.0; horizon * n * n],
            b: vec![0.0; horizon * n * m],
            defects: vec![0.0; horizon * n],
            g: vec![0.0; horizon * nc],
            gx: vec![0.0; horizon * nc * n],
            gu: vec![0.0; horizon * nc * m],
            qp,
            dx0: vec![0.0; n],
            dx: vec![0.0; (horizon + 1) * n],
            du: vec![0.0; horizon * m],
            prepared: false,
            prepare_failed: false,
            prepare_out_of_time: false,
            plan_held: false,
            u_hold: vec![0.0; m],
            xs_failed: vec![0.0; (horizon + 1) * n],
            us_failed: vec![0.0; horizon * m],
            has_solution: false,
            prepare_timings: Timings::default(),
            last: None,
            ocp,
            settings,
            dynamics,
            constraint,
        })
    }

    /// The problem.
    pub fn ocp(&self) -> &Ocp {
        &self.ocp
    }
    /// The settings.
    pub fn settings(&self) -> &RtiSettings {
        &self.settings
    }
    /// The QP form in use ([`QpForm::Auto`] resolved).
    pub fn qp_form(&self) -> QpForm {
        self.qp.form()
    }
    /// How many QPs the structured path ([`QpForm::Riccati`]) could not solve and handed to
    /// Clarabel since construction (0 for the other forms).
    pub fn structured_fallbacks(&self) -> u64 {
        self.qp.structured_fallbacks()
    }
    /// A copy of the QP of the last `prepare()` with the initial-state step of the last
    /// `feedback()`: to replay it, e.g. as a regression fixture. Allocates (diagnostics, not
    /// for the control loop); `None` for a problem with path constraints.
    pub fn qp_snapshot(&self) -> Option<QpSnapshot> {
        (self.g.is_empty()).then(|| QpSnapshot {
            ocp: self.ocp.clone(),
            settings: self.qp.settings(),
            a: self.a.clone(),
            b: self.b.clone(),
            defects: self.defects.clone(),
            xb: self.xb.clone(),
            ub: self.ub.clone(),
            x_ref: self.x_ref.clone(),
            u_ref: self.u_ref.clone(),
            dx0: self.dx0.clone(),
        })
    }
    /// The dynamics.
    pub fn dynamics(&self) -> &D {
        &self.dynamics
    }
    /// The dynamics, mutably: e.g. to copy new residual weights in between steps. The next
    /// `prepare()` linearizes with them.
    pub fn dynamics_mut(&mut self) -> &mut D {
        self.unprepare();
        &mut self.dynamics
    }
    /// Predicted states of the last plan (`(N + 1) x n`).
    pub fn predicted_states(&self) -> &[f64] {
        &self.xs
    }
    /// Inputs of the last plan (`N x m`).
    pub fn predicted_inputs(&self) -> &[f64] {
        &self.us
    }
    /// State components that have a soft bound (the columns of [`RtiSolver::slacks`]).
    pub fn soft_components(&self) -> &[usize] {
        self.qp.soft_components()
    }
    /// Slacks of the soft state box (`N x soft components`).
    pub fn slacks(&self) -> &[f64] {
        &self.slacks
    }
    /// Report of the last control step.
    pub fn last_report(&self) -> Option<&StepReport> {
        self.last.as_ref()
    }
    /// State reference (`(N + 1) x n`).
    pub fn state_reference(&self) -> &[f64] {
        &self.x_ref
    }
    /// Input reference (`N x m`).
    pub fn input_reference(&self) -> &[f64] {
        &self.u_ref
    }

    /// Sets the state reference of every stage (`(N + 1) x n`, tracking) .
    pub fn set_state_reference(&mut self, x_ref: &[f64]) -> Result<()> {
        check_len("state reference", x_ref, self.x_ref.len())?;
        check_finite("state reference", x_ref)?;
        self.x_ref.copy_from_slice(x_ref);
        self.unprepare();
        Ok(())
    }
    /// Sets the input reference of every stage (`N x m`).
    pub fn set_input_reference(&mut self, u_ref: &[f64]) -> Result<()> {
        check_len("input reference", u_ref, self.u_ref.len())?;
        check_finite("input reference", u_ref)?;
        self.u_ref.copy_from_slice(u_ref);
        self.unprepare();
        Ok(())
    }
    /// Sets the same state and input reference on every stage (stabilization).
    pub fn set_constant_reference(&mut self, x_ref: &[f64], u_ref: &[f64]) -> Result<()> {
        let (n, m) = (self.ocp.n, self.ocp.m);
        check_len("state reference", x_ref, n)?;
        check_len("input reference", u_ref, m)?;
        check_finite("state reference", x_ref)?;
        check_finite("input reference", u_ref)?;
        for row in self.x_ref.chunks_exact_mut(n) {
            row.copy_from_slice(x_ref);
        }
        for row in self.u_ref.chunks_exact_mut(m.max(1)).take(self.ocp.horizon) {
            row[..m].copy_from_slice(u_ref);
        }
        self.unprepare();
        Ok(())
    }

    /// Sets the linearization point: states `(N + 1) x n` and inputs `N x m`.
    pub fn set_initial_guess(&mut self, states: &[f64], inputs: &[f64]) -> Result<()> {
        check_len("initial guess states", states, self.xb.len())?;
        check_len("initial guess inputs", inputs, self.ub.len())?;
        check_finite("initial guess states", states)?;
        check_finite("initial guess inputs", inputs)?;
        self.xb.copy_from_slice(states);
        self.ub.copy_from_slice(inputs);
        self.xs.copy_from_slice(states);
        self.us.copy_from_slice(inputs);
        self.has_solution = false;
        self.plan_held = false;
        self.unprepare();
        Ok(())
    }

    /// Initializes the plan of a new episode from the measured state `x0` and the input guess
    /// `u` (clamped to the box), as [`RtiSettings::initial_plan`] says: `x0` at every stage
    /// ([`InitialPlan::Hold`]), the model simulated under `u` ([`InitialPlan::Rollout`]), or
    /// the plan of [`RtiSolver::set_initial_guess`] ([`InitialPlan::Guess`]).
    /// Where a rollout fails or leaves the finite numbers (a learned model that has gone wild),
    /// it holds the last finite state instead: a poor guess that the next steps improve or fall
    /// back from, rather than an error between episodes.
    pub fn initialize(&mut self, x0: &[f64], u: &[f64]) -> Result<()> {
        self.initialize_with(self.settings.initial_plan, x0, u)
    }

    /// Sets the plan to `x0` at every stage and `u` (clamped to the box) at every input,
    /// whatever [`RtiSettings::initial_plan`] says: a plan that needs nothing of the model, to
    /// restart from after the model has failed.
    pub fn hold(&mut self, x0: &[f64], u: &[f64]) -> Result<()> {
        self.initialize_with(InitialPlan::Hold, x0, u)
    }

    fn initialize_with(&mut self, plan: InitialPlan, x0: &[f64], u: &[f64]) -> Result<()> {
        let (n, m) = (self.ocp.n, self.ocp.m);
        check_len("x0", x0, n)?;
        check_len("u", u, m)?;
        check_finite("x0", x0)?;
        check_finite("u", u)?;
        if plan == InitialPlan::Guess {
            // `xs` and `us` hold the guess (or the last solution, if none was set since).
            self.xb.copy_from_slice(&self.xs);
            self.ub.copy_from_slice(&self.us);
            self.has_solution = false;
            self.unprepare();
            return Ok(());
        }
        self.ub[..m].copy_from_slice(u);
        self.ocp.clamp_input(&mut self.ub[..m]);
        self.xb[..n].copy_from_slice(x0);
        // Once holding (by choice, or after a rollout diverged), every later stage repeats.
        let mut holding = plan == InitialPlan::Hold;
        for k in 0..self.ocp.horizon {
            self.ub.copy_within(..m, k * m);
            let uc = &self.ub[..m];
            let (done, rest) = self.xb.split_at_mut((k + 1) * n);
            let (previous, next) = (&done[k * n..], &mut rest[..n]);
            holding = holding
                || self.rk4.step(&mut self.dynamics, previous, uc, self.ocp.dt, next).is_err()
                || next.iter().any(|v| !v.is_finite());
            if holding {
                next.copy_from_slice(previous);
            }
        }
        self.plan_held = plan == InitialPlan::Hold;
        // The guess is finite by construction: use it as the plan, as `set_initial_guess` would.
        self.xs.copy_from_slice(&self.xb);
        self.us.copy_from_slice(&self.ub);
        self.has_solution = false;
        self.unprepare();
        Ok(())
    }

    fn shift(&mut self) {
        let (n, m, horizon) = (self.ocp.n, self.ocp.m, self.ocp.horizon);
        self.xb[..horizon * n].copy_from_slice(&self.xs[n..]);
        self.xb[horizon * n..].copy_from_slice(&self.xs[horizon * n..]);
        if horizon > 1 {
            self.ub[..(horizon - 1) * m].copy_from_slice(&self.us[m..]);
        }
        self.ub[(horizon - 1) * m..].copy_from_slice(&self.us[(horizon - 1) * m..]);
    }

    /// Preparation phase: shift the last plan (per the warm-start policy), linearize along it
    /// and condense the QP. On a linearization failure the error is returned and the next
    /// `feedback` falls back; so it does, with no error, when the linearization outlasts the
    /// step budget.
    pub fn prepare(&mut self) -> Result<()> {
        self.prepare_until(Deadline::after(self.settings.step_budget))
    }

    fn prepare_until(&mut self, deadline: Deadline) -> Result<()> {
        if self.has_solution {
            match self.settings.warm_start {
                WarmStart::Shift => self.shift(),
                WarmStart::Keep => {
                    self.xb.copy_from_slice(&self.xs);
                    self.ub.copy_from_slice(&self.us);
                }
            }
            self.has_solution = false;
            self.plan_held = false;
        }
        self.linearize_and_condense(deadline)
    }

    /// Linearizes along `(xb, ub)` and builds the QP. Stopping at `deadline` is not an error:
    /// `prepare_out_of_time` is set and the next feedback falls back.
    fn linearize_and_condense(&mut self, deadline: Deadline) -> Result<()> {
        self.prepared = false;
        self.prepare_failed = true;
        self.prepare_out_of_time = false;
        let (n, m, horizon, nc) = (self.ocp.n, self.ocp.m, self.ocp.horizon, self.g.len() / self.ocp.horizon.max(1));
        let t0 = Instant::now();
        let linearized = self.rk4.step_batch_with_sensitivities_interruptible(
            &mut self.dynamics,
            &self.xb[..horizon * n],
            &self.ub,
            self.ocp.dt,
            (&mut self.phi, &mut self.a, &mut self.b),
            &deadline,
        );
        if let Err(DynamicsError::Interrupted(_)) = linearized {
            self.out_of_time_in_prepare(t0);
            return Ok(());
        }
        linearized?;
        for i in 0..horizon * n {
            self.defects[i] = self.phi[i] - self.xb[n + i];
        }
        if let Some(c) = self.constraint.as_mut() {
            for k in 0..horizon {
                c.eval(
                    &self.xb[k * n..(k + 1) * n],
                    &self.ub[k * m..(k + 1) * m],
                    &mut self.g[k * nc..(k + 1) * nc],
                    &mut self.gx[k * nc * n..(k + 1) * nc * n],
                    &mut self.gu[k * nc * m..(k + 1) * nc * m],
                )?;
            }
            check_finite("path constraint values", &self.g)?;
            check_finite("path constraint Jacobians", &self.gx)?;
            check_finite("path constraint Jacobians", &self.gu)?;
        }
        if deadline.passed() {
            // No time left to build the QP (condensing is about one RK stage's work).
            self.out_of_time_in_prepare(t0);
            return Ok(());
        }
        let t1 = Instant::now();
        self.qp.build(&self.ocp, &linearization!(self))?;
        let t2 = Instant::now();
        self.prepare_timings = Timings {
            linearization_us: (t1 - t0).as_secs_f64() * 1e6,
            qp_build_us: (t2 - t1).as_secs_f64() * 1e6,
            qp_us: 0.0,
            total_us: (t2 - t0).as_secs_f64() * 1e6,
        };
        self.prepared = true;
        self.prepare_failed = false;
        Ok(())
    }

    /// The QP built by the last `prepare()` no longer applies (the plan, the references or the
    /// model changed, or a feedback used it).
    fn unprepare(&mut self) {
        self.prepared = false;
        self.prepare_failed = false;
        self.prepare_out_of_time = false;
    }

    /// A preparation stopped at the step budget's deadline: the next feedback falls back.
    fn out_of_time_in_prepare(&mut self, started: Instant) {
        self.prepare_out_of_time = true;
        let spent = started.elapsed().as_secs_f64() * 1e6;
        self.prepare_timings = Timings { linearization_us: spent, total_us: spent, ..Timings::default() };
    }

    /// Feedback phase: embeds the measured state `x0`, solves the QP and writes the first input
    /// of the plan to `u0`. A NaN or infinite `x0` is an error (nothing is solved); a failing QP
    /// is not: the status is [`SolverStatus::Fallback`] and `u0` comes from the shifted previous
    /// plan, clamped to the input box.
    ///
    /// With a step budget, the QP gets what `prepare()` left of it.
    pub fn feedback(&mut self, x0: &[f64], u0: &mut [f64]) -> Result<StepReport> {
        // Only a preparation since the last feedback has spent part of the budget.
        let spent = if self.prepared || self.prepare_out_of_time { self.prepare_timings.total_us * 1e-6 } else { 0.0 };
        // An infinite budget leaves an infinite remainder, which `Deadline::after` reads as none.
        let left = self.settings.step_budget - spent;
        self.feedback_until(x0, u0, Deadline::after(left.max(0.0)))
    }

    fn feedback_until(&mut self, x0: &[f64], u0: &mut [f64], deadline: Deadline) -> Result<StepReport> {
        let (n, m) = (self.ocp.n, self.ocp.m);
        check_len("x0", x0, n)?;
        check_len("u0", u0, m)?;
        check_finite("x0", x0)?;
        let t0 = Instant::now();
        let prepare_timings = self.prepare_timings;
        let mut out_of_budget = (self.prepared && deadline.passed()) || self.prepare_out_of_time;
        let (status, outcome) = if self.prepared && !out_of_budget {
            let (mut status, mut outcome) = self.solve_prepared(x0, deadline);
            let out_of_time = status == SolverStatus::Fallback(QpFailure::MaxTime) || deadline.passed();
            if !status.is_solved() && !self.plan_held && !out_of_time {
                // The plan the QP was linearized along may hold the blow-up (an unstable
                // prediction of the last solution, shifted in): once more from a plan held at
                // the measured state, which needs nothing of it (docs/decisions.md, "Recovery").
                // Not after a QP that ran out of time: the retry would double the time.
                let failed = outcome;
                self.xs_failed.copy_from_slice(&self.xs);
                self.us_failed.copy_from_slice(&self.us);
                self.u_hold.copy_from_slice(&self.ub[..m]);
                let u = std::mem::take(&mut self.u_hold);
                let held = self.initialize_with(InitialPlan::Hold, x0, &u).is_ok()
                    && self.linearize_and_condense(deadline).is_ok()
                    && self.prepared
                    && {
                        (status, outcome) = self.solve_prepared(x0, deadline);
                        status.is_solved()
                    };
                self.u_hold = u;
                if held {
                    outcome.iterations += failed.iterations;
                } else {
                    // Both failed: the step falls back to the shifted plan, as without the retry.
                    self.xs.copy_from_slice(&self.xs_failed);
                    self.us.copy_from_slice(&self.us_failed);
                    self.xb.copy_from_slice(&self.xs_failed);
                    self.ub.copy_from_slice(&self.us_failed);
                    (status, outcome) = (step_status(&failed), failed);
                }
            }
            (status, outcome)
        } else {
            self.fallback();
            let why = match (out_of_budget, self.prepare_failed) {
                (true, _) => QpFailure::MaxTime,
                (false, true) => QpFailure::LinearizationFailed,
                (false, false) => QpFailure::NotPrepared,
            };
            (SolverStatus::Fallback(why), QpOutcome::failed(why, 0))
        };
        // The budget ran out if the step stopped at its deadline or ended after it.
        out_of_budget |= deadline.passed();
        u0.copy_from_slice(&self.us[..m]);
        self.ocp.clamp_input(u0);
        self.unprepare();
        self.has_solution = true;
        let qp_us = t0.elapsed().as_secs_f64() * 1e6;
        let mut timings = prepare_timings;
        timings.qp_us = qp_us;
        timings.total_us += qp_us;
        let qp_form = match (self.qp.form(), outcome.structured_failure) {
            (QpForm::Riccati, Some(_)) => QpForm::Sparse,
            (form, _) => form,
        };
        let report = StepReport {
            status,
            qp_iterations: outcome.iterations,
            qp_form,
            structured_failure: outcome.structured_failure,
            qp_residuals: if status.is_solved() { outcome.residuals } else { None },
            timings,
            cost: self.plan_cost(),
            out_of_budget,
        };
        self.last = Some(report);
        Ok(report)
    }

    /// Solves the prepared QP for the measured `x0` by `deadline` and takes its step, or
    /// falls back.
    fn solve_prepared(&mut self, x0: &[f64], deadline: Deadline) -> (SolverStatus, QpOutcome) {
        for i in 0..self.ocp.n {
            self.dx0[i] = x0[i] - self.xb[i];
        }
        let outcome = self.qp.solve(&self.ocp, &linearization!(self), &self.dx0, deadline);
        let status = step_status(&outcome);
        if status.is_solved() {
            self.take_step(x0);
        } else {
            self.fallback();
        }
        (status, outcome)
    }

    /// `prepare()` then `feedback(x0)`: one control step. A preparation failure is reported as
    /// a fallback, not as an error (only bad input is an error).
    pub fn step(&mut self, x0: &[f64], u0: &mut [f64]) -> Result<StepReport> {
        self.step_until(x0, u0, Deadline::after(self.settings.step_budget))
    }

    /// [`RtiSolver::step`] that ends by `deadline` (or by the step budget, if that comes
    /// first): for a caller that spends part of a control period elsewhere.
    pub fn step_by(&mut self, x0: &[f64], u0: &mut [f64], deadline: Instant) -> Result<StepReport> {
        self.step_until(x0, u0, Deadline::after(self.settings.step_budget).min(Deadline(Some(deadline))))
    }

    fn step_until(&mut self, x0: &[f64], u0: &mut [f64], deadline: Deadline) -> Result<StepReport> {
        match self.prepare_until(deadline) {
            Ok(()) | Err(MpcError::Dynamics(_) | MpcError::NonFinite(_) | MpcError::Constraint(_)) => {
                self.feedback_until(x0, u0, deadline)
            }
            Err(e) => Err(e),
        }
    }

    /// The full Gauss-Newton step from the QP solution: `x = xb + dx`, `u = ub + du`, with
    /// `dx_0 = x0 - xb_0`.
    fn take_step(&mut self, x0: &[f64]) {
        self.qp.step(&linearization!(self), &self.dx0, &mut self.dx, &mut self.du, &mut self.slacks);
        for ((x, xb), dx) in self.xs.iter_mut().zip(&self.xb).zip(&self.dx) {
            *x = xb + dx;
        }
        for ((u, ub), du) in self.us.iter_mut().zip(&self.ub).zip(&self.du) {
            *u = ub + du;
        }
        let n = self.ocp.n;
        self.xs[..n].copy_from_slice(x0);
    }

    fn fallback(&mut self) {
        let m = self.ocp.m;
        self.xs.copy_from_slice(&self.xb);
        self.us.copy_from_slice(&self.ub);
        for k in 0..self.ocp.horizon {
            self.ocp.clamp_input(&mut self.us[k * m..(k + 1) * m]);
        }
        self.slacks.fill(0.0);
    }

    /// Cost of the current plan.
    fn plan_cost(&self) -> f64 {
        let (n, m, horizon) = (self.ocp.n, self.ocp.m, self.ocp.horizon);
        let quad = |w: &[f64], v: &dyn Fn(usize) -> f64, d: usize| {
            let mut s = 0.0;
            for i in 0..d {
                for j in 0..d {
                    s += v(i) * w[i * d + j] * v(j);
                }
            }
            s
        };
        let mut cost = 0.0;
        for k in 0..=horizon {
            let w = if k == horizon { &self.ocp.q_terminal } else { &self.ocp.q };
            cost += quad(w, &|i| self.xs[k * n + i] - self.x_ref[k * n + i], n);
            if k < horizon {
                cost += quad(&self.ocp.r, &|i| self.us[k * m + i] - self.u_ref[k * m + i], m);
            }
        }
        if let Some(sb) = &self.ocp.soft_box {
            cost += self.slacks.iter().map(|s| sb.penalty.linear * s + sb.penalty.quadratic * s * s).sum::<f64>();
        }
        cost
    }

    /// Sequential quadratic programming to convergence from the current guess (offline use and
    /// tests): full Gauss-Newton steps with the accurate QP settings until the step is below
    /// `sqp_tolerance`. The plan is then available as after a control step, and the next
    /// `prepare()` shifts it.
    pub fn solve(&mut self, x0: &[f64]) -> Result<SqpReport> {
        self.solve_interruptible(x0, &Never)
    }

    /// [`RtiSolver::solve`], asking `interrupt` before every SQP iteration: once it is
    /// requested the solve stops with [`MpcError::Interrupted`], the QP settings restored and
    /// the plan that of the last finished iteration.
    pub fn solve_interruptible(&mut self, x0: &[f64], interrupt: &dyn Interrupt) -> Result<SqpReport> {
        let n = self.ocp.n;
        check_len("x0", x0, n)?;
        check_finite("x0", x0)?;
        let rti_qp = self.qp.settings();
        self.qp.set_settings(self.settings.offline_qp)?;
        if self.has_solution {
            self.xb.copy_from_slice(&self.xs);
            self.ub.copy_from_slice(&self.us);
            self.has_solution = false;
        }
        let mut report = SqpReport {
            status: SqpStatus::MaxIterations,
            iterations: 0,
            qp_iterations: 0,
            step_norm: f64::INFINITY,
            cost: 0.0,
        };
        let result = (|| -> Result<()> {
            for it in 0..self.settings.sqp_max_iterations {
                interrupt.check()?;
                self.linearize_and_condense(Deadline(None))?;
                for i in 0..n {
                    self.dx0[i] = x0[i] - self.xb[i];
                }
                let outcome = self.qp.solve(&self.ocp, &linearization!(self), &self.dx0, Deadline(None));
                report.qp_iterations += outcome.iterations;
                report.iterations = it + 1;
                if let Some(f) = outcome.failure {
                    report.status = SqpStatus::QpFailed(f);
                    self.xs.copy_from_slice(&self.xb);
                    self.us.copy_from_slice(&self.ub);
                    return Ok(());
                }
                self.take_step(x0);
                let step = self
                    .xs
                    .iter()
                    .zip(&self.xb)
                    .chain(self.us.iter().zip(&self.ub))
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                report.step_norm = step;
                self.xb.copy_from_slice(&self.xs);
                self.ub.copy_from_slice(&self.us);
                if step <= self.settings.sqp_tolerance {
                    report.status = SqpStatus::Converged;
                    return Ok(());
                }
            }
            Ok(())
        })();
        self.qp.set_settings(rti_qp)?;
        // Whatever happened, the last QP built is not one for the plan now held.
        self.unprepare();
        result?;
        self.has_solution = true;
        report.cost = self.plan_cost();
        Ok(report)
    }

    /// Multipliers of the input bounds of the last QP, `(upper, lower)`, each `N x m`.
    pub fn input_bound_multipliers(&self, upper: &mut [f64], lower: &mut [f64]) -> Result<()> {
        check_len("upper multipliers", upper, self.us.len())?;
        check_len("lower multipliers", lower, self.us.len())?;
        self.bound_multipliers(true, upper, lower);
        Ok(())
    }

    /// Multipliers of the hard state bounds of the last QP, `(upper, lower)`, each `(N + 1) x n`.
    pub fn state_bound_multipliers(&self, upper: &mut [f64], lower: &mut [f64]) -> Result<()> {
        check_len("upper multipliers", upper, self.xs.len())?;
        check_len("lower multipliers", lower, self.xs.len())?;
        self.bound_multipliers(false, upper, lower);
        Ok(())
    }

    /// The duals of the input (`inputs`) or hard state bound rows, stage by stage, zero where a
    /// bound is infinite.
    fn bound_multipliers(&self, inputs: bool, upper: &mut [f64], lower: &mut [f64]) {
        let (n, m) = (self.ocp.n, self.ocp.m);
        upper.fill(0.0);
        lower.fill(0.0);
        self.qp.bound_duals(&mut |row, dual| match (row, inputs) {
            (BoundRow::InputUpper { k, j }, true) => upper[k * m + j] = dual,
            (BoundRow::InputLower { k, j }, true) => lower[k * m + j] = dual,
            (BoundRow::StateUpper { k, i }, false) => upper[k * n + i] = dual,
            (BoundRow::StateLower { k, i }, false) => lower[k * n + i] = dual,
            _ => {}
        });
    }

    /// The RK4 discretization the solver uses (for checks on its plans).
    pub fn integrator(&mut self) -> (&mut Rk4, &mut D) {
        (&mut self.rk4, &mut self.dynamics)
    }
}
