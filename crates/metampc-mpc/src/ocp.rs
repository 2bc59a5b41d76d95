//! The optimal control problem.
//!
//! Over a horizon of `N` shooting intervals of length `dt`,
//!
//! ```text
//! min  sum_{k<N} |x_k - xr_k|_Q^2 + |u_k - ur_k|_R^2  +  |x_N - xr_N|_{Q_N}^2  +  slack penalty
//! s.t. x_0 = x(t),  x_{k+1} = phi(x_k, u_k)            (RK4 over dt, multiple shooting)
//!      u_min <= u_k <= u_max                           (input box)
//!      x_min <= x_k <= x_max,  k = 1..N                (optional hard state box)
//!      lo - s_k <= x_k <= hi + s_k, s_k >= 0,  k = 1..N   (optional soft state box)
//!      g(x_k, u_k) <= 0,  k = 0..N-1                   (optional user constraints)
//! ```
//!
//! with `|v|_M^2 = v^T M v`. The soft box adds `w1 sum s + w2 sum s^2` to the cost: an L1 penalty
//! is exact (the constraint holds whenever it can) and an L2 penalty smooth; either keeps the QP
//! feasible whatever the measured state. Bounds may be infinite component-wise (no row is made
//! for an infinite bound).

use metampc_core::{InvalidSetting, limits};

use crate::error::{MpcError, Result};

/// Penalty on the slacks of the soft state box: `linear * sum s + quadratic * sum s^2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlackPenalty {
    /// L1 weight (exact penalty when large enough).
    pub linear: f64,
    /// L2 weight.
    pub quadratic: f64,
}

/// A state box; components may be infinite.
#[derive(Clone, Debug, PartialEq)]
pub struct StateBox {
    /// Lower bounds (`-inf` for none).
    pub lower: Vec<f64>,
    /// Upper bounds (`+inf` for none).
    pub upper: Vec<f64>,
}

/// A soft state box with its slack penalty.
#[derive(Clone, Debug, PartialEq)]
pub struct SoftStateBox {
    /// The box.
    pub bounds: StateBox,
    /// The penalty on its violation.
    pub penalty: SlackPenalty,
}

/// User path constraints `g(x, u) <= 0` with their Jacobians, linearized at every iteration.
pub trait PathConstraint: Send {
    /// Number of constraints.
    fn dim(&self) -> usize;
    /// Writes `g(x, u)`, `dg/dx` (`dim x n`, row-major) and `dg/du` (`dim x m`).
    fn eval(&mut self, x: &[f64], u: &[f64], g: &mut [f64], dgdx: &mut [f64], dgdu: &mut [f64]) -> Result<()>;
}

/// A validated optimal control problem (see the module docs). Build it with [`Ocp::builder`].
#[derive(Clone, Debug, PartialEq)]
pub struct Ocp {
    pub(crate) n: usize,
    pub(crate) m: usize,
    pub(crate) horizon: usize,
    pub(crate) dt: f64,
    pub(crate) rk4_substeps: usize,
    pub(crate) q: Vec<f64>,
    pub(crate) r: Vec<f64>,
    pub(crate) q_terminal: Vec<f64>,
    pub(crate) u_min: Vec<f64>,
    pub(crate) u_max: Vec<f64>,
    pub(crate) state_box: Option<StateBox>,
    pub(crate) soft_box: Option<SoftStateBox>,
}

impl Ocp {
    /// Multiplies the stage weights `Q` and `R` by `factor`, leaving the terminal weight:
    /// `factor = dt` gives acados' `cost_scaling`, `J = sum_k dt (|x_k - r_k|_Q^2 +
    /// |u_k - v_k|_R^2) + |x_N - r_N|_{Q_N}^2`, the integral of the stage cost instead of its
    /// sum, as the authors' solver poses it. Weights of a problem already in a solver do not
    /// change.
    pub fn scale_stage_weights(&mut self, factor: f64) -> Result<()> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(MpcError::from(metampc_core::InvalidSetting::new(
                "stage weight scale",
                format!("{factor} must be positive and finite"),
            )));
        }
        self.q.iter_mut().chain(self.r.iter_mut()).for_each(|w| *w *= factor);
        Ok(())
    }

    /// A builder for a problem with `n` states and `m` inputs.
    ///
    /// `n` and `m` are at most [`metampc_core::limits::MAX_DIM`] (checked by `build`; the default
    /// weights are not allocated above it).
    pub fn builder(n: usize, m: usize) -> OcpBuilder {
        let within = |d: usize| if d <= metampc_core::limits::MAX_DIM { d } else { 0 };
        OcpBuilder {
            n,
            m,
            horizon: 20,
            dt: 0.05,
            rk4_substeps: 1,
            q: diag(&vec![1.0; within(n)]),
            r: diag(&vec![1.0; within(m)]),
            q_terminal: None,
            u_min: vec![f64::NEG_INFINITY; within(m)],
            u_max: vec![f64::INFINITY; within(m)],
            state_box: None,
            soft_box: None,
        }
    }
    /// State dimension.
    pub fn state_dim(&self) -> usize {
        self.n
    }
    /// Input dimension.
    pub fn input_dim(&self) -> usize {
        self.m
    }
    /// Number of shooting intervals `N`.
    pub fn horizon(&self) -> usize {
        self.horizon
    }
    /// Length of one shooting interval.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// RK4 substeps per interval.
    pub fn rk4_substeps(&self) -> usize {
        self.rk4_substeps
    }
    /// Stage state weight `Q` (`n x n`, row-major).
    pub fn state_weight(&self) -> &[f64] {
        &self.q
    }
    /// Stage input weight `R` (`m x m`).
    pub fn input_weight(&self) -> &[f64] {
        &self.r
    }
    /// Terminal weight `Q_N`.
    pub fn terminal_weight(&self) -> &[f64] {
        &self.q_terminal
    }
    /// Input lower bounds.
    pub fn input_lower(&self) -> &[f64] {
        &self.u_min
    }
    /// Input upper bounds.
    pub fn input_upper(&self) -> &[f64] {
        &self.u_max
    }
    /// The hard state box, if any.
    pub fn state_box(&self) -> Option<&StateBox> {
        self.state_box.as_ref()
    }
    /// The soft state box, if any.
    pub fn soft_state_box(&self) -> Option<&SoftStateBox> {
        self.soft_box.as_ref()
    }
    /// `u` clamped to the input box.
    pub fn clamp_input(&self, u: &mut [f64]) {
        for ((v, lo), hi) in u.iter_mut().zip(&self.u_min).zip(&self.u_max) {
            *v = v.clamp(*lo, *hi);
        }
    }
}

/// A row-major diagonal matrix.
pub fn diag(d: &[f64]) -> Vec<f64> {
    let n = d.len();
    let mut m = vec![0.0; n * n];
    for (i, v) in d.iter().enumerate() {
        m[i * n + i] = *v;
    }
    m
}

/// `diag(d)`, or nothing when `d` is longer than [`limits::MAX_DIM`] (then `build` refuses the
/// weight's size instead of the `d.len()^2` entries being allocated).
fn bounded_diag(d: &[f64]) -> Vec<f64> {
    if d.len() <= limits::MAX_DIM { diag(d) } else { Vec::new() }
}

/// Builder of [`Ocp`]; `build` validates every setting.
#[derive(Clone, Debug)]
pub struct OcpBuilder {
    n: usize,
    m: usize,
    horizon: usize,
    dt: f64,
    rk4_substeps: usize,
    q: Vec<f64>,
    r: Vec<f64>,
    q_terminal: Option<Vec<f64>>,
    u_min: Vec<f64>,
    u_max: Vec<f64>,
    state_box: Option<StateBox>,
    soft_box: Option<SoftStateBox>,
}

impl OcpBuilder {
    /// Number of shooting intervals `N` (default 20).
    pub fn horizon(mut self, horizon: usize) -> Self {
        self.horizon = horizon;
        self
    }
    /// Shooting interval length (default 0.05 s).
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }
    /// RK4 substeps per interval (default 1).
    pub fn rk4_substeps(mut self, substeps: usize) -> Self {
        self.rk4_substeps = substeps;
        self
    }
    /// Full stage state weight `Q` (`n x n`, row-major, symmetric positive semidefinite).
    pub fn state_weight(mut self, q: &[f64]) -> Self {
        self.q = q.to_vec();
        self
    }
    /// Diagonal stage state weight.
    pub fn state_weight_diag(self, d: &[f64]) -> Self {
        let q = bounded_diag(d);
        self.state_weight(&q)
    }
    /// Full stage input weight `R`.
    pub fn input_weight(mut self, r: &[f64]) -> Self {
        self.r = r.to_vec();
        self
    }
    /// Diagonal stage input weight.
    pub fn input_weight_diag(self, d: &[f64]) -> Self {
        let r = bounded_diag(d);
        self.input_weight(&r)
    }
    /// Full terminal weight `Q_N` (default: `Q`).
    pub fn terminal_weight(mut self, q: &[f64]) -> Self {
        self.q_terminal = Some(q.to_vec());
        self
    }
    /// Diagonal terminal weight.
    pub fn terminal_weight_diag(self, d: &[f64]) -> Self {
        let q = bounded_diag(d);
        self.terminal_weight(&q)
    }
    /// Input box.
    pub fn input_bounds(mut self, lower: &[f64], upper: &[f64]) -> Self {
        self.u_min = lower.to_vec();
        self.u_max = upper.to_vec();
        self
    }
    /// Hard state box on stages `1..=N`.
    pub fn state_bounds(mut self, lower: &[f64], upper: &[f64]) -> Self {
        self.state_box = Some(StateBox { lower: lower.to_vec(), upper: upper.to_vec() });
        self
    }
    /// Soft state box on stages `1..=N` with its slack penalty.
    pub fn soft_state_bounds(mut self, lower: &[f64], upper: &[f64], penalty: SlackPenalty) -> Self {
        self.soft_box =
            Some(SoftStateBox { bounds: StateBox { lower: lower.to_vec(), upper: upper.to_vec() }, penalty });
        self
    }

    /// The validated problem: every size within [`metampc_core::limits`] (`MAX_DIM`,
    /// `MAX_HORIZON`, `MAX_SUBSTEPS`, and `horizon (n + m)^2 <= MAX_ELEMENTS`).
    pub fn build(self) -> Result<Ocp> {
        let (n, m) = (self.n, self.m);
        let invalid = |name: &'static str, reason: String| Err(MpcError::from(InvalidSetting::new(name, reason)));
        if n == 0 {
            return invalid("state_dim", "the state dimension must be positive".into());
        }
        limits::dim("state_dim", n)?;
        limits::dim("input_dim", m)?;
        limits::horizon("horizon", self.horizon)?;
        limits::substeps("rk4_substeps", self.rk4_substeps)?;
        limits::elements("horizon x (state_dim + input_dim)^2", &[self.horizon, n + m, n + m])?;
        if self.horizon == 0 {
            return invalid("horizon", "the horizon must have at least one interval".into());
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return invalid("dt", format!("{} must be positive and finite", self.dt));
        }
        if self.rk4_substeps == 0 {
            return invalid("rk4_substeps", "must be at least 1".into());
        }
        let q_terminal = self.q_terminal.clone().unwrap_or_else(|| self.q.clone());
        check_weight("Q", &self.q, n)?;
        check_weight("R", &self.r, m)?;
        check_weight("Q_N", &q_terminal, n)?;
        check_box("input_bounds", &self.u_min, &self.u_max, m)?;
        if let Some(b) = &self.state_box {
            check_box("state_box", &b.lower, &b.upper, n)?;
        }
        if let Some(s) = &self.soft_box {
            check_box("soft_box", &s.bounds.lower, &s.bounds.upper, n)?;
            let SlackPenalty { linear, quadratic } = s.penalty;
            if !(linear.is_finite() && quadratic.is_finite() && linear >= 0.0 && quadratic >= 0.0)
                || linear + quadratic == 0.0
            {
                return invalid(
                    "soft_box.penalty",
                    format!("slack penalty ({linear}, {quadratic}) must be finite, non-negative and not both zero"),
                );
            }
        }
        Ok(Ocp {
            n,
            m,
            horizon: self.horizon,
            dt: self.dt,
            rk4_substeps: self.rk4_substeps,
            q: self.q,
            r: self.r,
            q_terminal,
            u_min: self.u_min,
            u_max: self.u_max,
            state_box: self.state_box,
            soft_box: self.soft_box,
        })
    }
}

fn check_weight(name: &'static str, w: &[f64], dim: usize) -> Result<()> {
    let invalid = |reason: String| Err(MpcError::from(InvalidSetting::new(name, reason)));
    if w.len() != dim * dim {
        return invalid(format!("{name} must be {dim} x {dim} ({} entries), got {}", dim * dim, w.len()));
    }
    if !w.iter().all(|v| v.is_finite()) {
        return invalid(format!("{name} has non-finite entries"));
    }
    for i in 0..dim {
        for j in 0..i {
            if (w[i * dim + j] - w[j * dim + i]).abs() > 1e-12 * (1.0 + w[i * dim + j].abs()) {
                return invalid(format!("{name} is not symmetric at ({i}, {j})"));
            }
        }
    }
    if dim > 0 {
        let eig = nalgebra::DMatrix::from_row_slice(dim, dim, w).symmetric_eigenvalues();
        let min = eig.iter().copied().fold(f64::INFINITY, f64::min);
        let max = eig.iter().copied().fold(0.0f64, f64::max);
        if min < -1e-12 * max.max(1.0) {
            return invalid(format!("{name} is not positive semidefinite (eigenvalue {min:e})"));
        }
    }
    Ok(())
}

fn check_box(name: &'static str, lower: &[f64], upper: &[f64], dim: usize) -> Result<()> {
    let invalid = |reason: String| Err(MpcError::from(InvalidSetting::new(name, reason)));
    if lower.len() != dim || upper.len() != dim {
        return invalid(format!("{name} bounds must have {dim} entries, got {} and {}", lower.len(), upper.len()));
    }
    for (i, (lo, hi)) in lower.iter().zip(upper).enumerate() {
        if lo.is_nan() || hi.is_nan() || lo > hi || *lo == f64::INFINITY || *hi == f64::NEG_INFINITY {
            return invalid(format!("{name} bound {i}: [{lo}, {hi}] is not an interval"));
        }
    }
    Ok(())
}
