//! The structured QP path: a Riccati-recursion interior-point method for box-constrained OCP QPs.
//!
//! The QP is the sparse one of `sparse.rs` (same variables, same objective
//! `1/2 w^T H w + h^T w` with `H = 2 blkdiag(Q, R, ..., Q_N)`, same bound rows and signs, so the
//! duals mean the same), with only input and state boxes:
//!
//! ```text
//! min  sum_k 1/2 x_k^T H_Q x_k + hx_k^T x_k + 1/2 u_k^T H_R u_k + hu_k^T u_k  + terminal
//! s.t. x_0 = dx_0,  x_{k+1} = A_k x_k + B_k u_k + d_k,   c_j w_{v_j} + s_j = b_j,  s >= 0
//! ```
//!
//! where `x, u` are the steps `dx, du`, and bound `j` acts on one variable `v_j` with sign
//! `c_j = +1` (upper) or `-1` (lower). It is solved by the algorithm of HPIPM's OCP QP IPM:
//! an infeasible primal-dual interior-point method with Mehrotra's predictor-corrector, whose
//! Newton systems are equality-constrained LQ problems solved by a Riccati recursion.
//!
//! **Newton system.** With multipliers `pi_{k+1}` of the dynamics and `lambda` of the bounds,
//! eliminating `ds` and `dlambda` from the linearized KKT conditions leaves, for the new
//! dynamics multipliers `pi+` directly,
//! `(H + C^T S^-1 Lambda C) dw + E^T pi+ = -(H w + h + C^T lambda) - C^T S^-1 (Lambda r_p - r_c)`
//! subject to `dx_{k+1} = A_k dx_k + B_k du_k + r_dyn_k`, `dx_0 = 0`, with the primal residual
//! `r_p = C w + s - b`, the dynamics residual `r_dyn`, and `r_c = s o lambda` (predictor) or
//! `s o lambda + ds_aff o dlambda_aff - sigma mu` (corrector, `sigma = (mu_aff / mu)^3`). The
//! barrier terms `lambda_j / s_j` sit on the diagonal, so each stage's Hessian stays
//! `blkdiag(H_Q + diag, H_R + diag)`. Then `ds = -r_p - C dw` and
//! `dlambda = S^-1 (-r_c - Lambda ds)`.
//!
//! **Riccati recursion.** Backward, from `P_N = H_QN + Sigma_N`:
//! `Hu_k = H_R + Sigma_u + B^T P_{k+1} B` (Cholesky), `G_k = B^T P_{k+1} A`,
//! `K_k = -Hu_k^-1 G_k`, `P_k = H_Q + Sigma_x + A^T P_{k+1} A + G_k^T K_k`; this matrix part is
//! factorized once per iteration and serves both the predictor and the corrector. The vector
//! part, per right-hand side: `v = P_{k+1} r_dyn_k + p_{k+1}`, `k_k = -Hu_k^-1 (g_u + B^T v)`,
//! `p_k = g_x + A^T v + G_k^T k_k`. Forward: `du_k = K_k dx_k + k_k`,
//! `dx_{k+1} = A_k dx_k + B_k du_k + r_dyn_k`, `pi+_{k+1} = P_{k+1} dx_{k+1} + p_{k+1}`. The
//! cost is `O(N (n + m)^3)` flops with no sparse bookkeeping.
//!
//! **Start and scale.** Let `kappa = max_ij |H_ij|` over the Hessian blocks, the cost's scale,
//! and `rho = max_ij |(H_R)_ij|` the input Hessian's (both positive, since `R` is positive
//! definite). The method starts cold and centred: `w = 0`, `s_j = max(b_j - c_j w_{v_j}, 1)`,
//! `lambda_j = rho / s_j`, so every product `s_j lambda_j` starts at `rho` (HPIPM starts at
//! `lambda = mu0 / s` too): the input bounds' multipliers live in the input weight's units.
//! When that attempt would need a centring step (below), breaks down or has not converged after
//! 25 iterations, the method restarts from `lambda_j = kappa / s_j` with the rest of the
//! iteration limit; that start is the robust one
//! on the cart-pole with stage costs x dt (below), and the restart costs nothing on the QPs the
//! first start solves (docs/decisions.md has the iteration counts). Multiplying the objective
//! by `c > 0` multiplies `rho`, `kappa`, the multipliers and `mu` by `c` and leaves `w`, `s`,
//! every step length and every test below unchanged: the iterates are the same for any scaling
//! of the cost (up to rounding), which `tests/integration/scale_invariance.rs` checks.
//!
//! **Centrality.** Mehrotra's step, the largest `alpha <= 1` with `s, lambda >= 0` times 0.995,
//! keeps the iterate interior but not centred. On the cart-pole with stage costs x dt (an input
//! Hessian of 0.01 against a terminal one of 10) that let the iteration cycle: an input jumped
//! between its two bounds every other iteration, with `mu` stuck near 0.1, until the iteration
//! limit. The step is therefore shortened by factors 0.8 (at most 30 times) until every product
//! lies within `[0.01, 100]` times their mean (a two-sided neighbourhood of the central path).
//! When no such step exists (the iterate has left the neighbourhood: on the unscaled cart-pole
//! 7 QPs in 50 000 then stalled at `alpha ~ 1e-3` for the whole iteration budget), the
//! iteration takes a pure centring step instead, the Newton step towards `s_j lambda_j = mu`
//! with the same factorization, shortened the same way; it brings the products together and
//! the next corrector steps are long again.
//!
//! **Termination**, all tests relative: stationarity (max norm, relative to the largest of
//! `kappa` and the max norms of the terms that make it up: `H w + h`, the dynamics terms and
//! the bound multipliers), dynamics and bound residuals (relative to the largest state, defect
//! or right-hand side, at least 1: these are in the units of the variables, which no cost
//! scaling changes) at most the tolerance `tol`, and the mean complementarity
//! `mu = s^T lambda / n_b` at most `max(tol^2, 1e-14) kappa` (an active bound with a multiplier
//! `lambda ~ kappa` sits `mu / lambda` from its limit; below 1e-14 the barrier terms
//! `lambda / s` swamp the factorization). At the iteration limit or the time limit
//! (`QpSettings::time_limit`, read once per iteration) the iterate is used when it is
//! *acceptable*, with its own status (`SolverStatus::Acceptable`, as HPIPM returns its iterate
//! at the limit and acados applies it): residuals at most `100 tol`, `mu` at most `tol kappa`.
//! A failed Cholesky factorization at an acceptable iterate gives `SolvedInaccurate`.
//! Otherwise a failed factorization, a non-finite value or the iteration limit hands the step to
//! Clarabel's sparse QP, which also gives the authoritative verdict on infeasible problems; at
//! the time limit there is no time left for it and the step falls back.
//!
//! **Layout.** Every matrix row and stage vector is a fixed-size array of 8, 16, 24 or 32
//! entries (the smallest that holds `max(n, m)`, zeros after), chosen at construction, and the
//! whole method is compiled per instruction set (`metampc_core::simd`): each row operation is
//! then a fixed run of vector instructions. `A^T`, `B^T` and `K^T` are kept beside `A`, `B`, `K`
//! so that every product with a vector is a sum of scaled rows. Measurements:
//! docs/decisions.md, "Box-constrained QPs go to a Riccati interior-point method".

use metampc_core::simd::{Kernel, active_path, run_on};
use metampc_core::{Deadline, InvalidSetting, NonFinite};

use crate::error::{MpcError, Result, check_finite};
use crate::ocp::Ocp;

use crate::qp::{
    ACCEPTABLE_FACTOR, BoundRow, Linearization, QpBackend, QpFailure, QpForm, QpLimit, QpOutcome, QpResiduals,
    QpSettings, STRUCTURED_MAX_WIDTH,
};
use crate::sparse::SparseQp;

/// The variable one bound acts on.
#[derive(Clone, Copy, Debug)]
enum Var {
    /// Input `j` of stage `k`.
    U { k: usize, j: usize },
    /// State `i` of stage `k` (`k >= 1`).
    X { k: usize, i: usize },
}

/// One bound row `sign * w_var + s = b`.
#[derive(Clone, Copy, Debug)]
struct Bound {
    row: BoundRow,
    var: Var,
    sign: f64,
}

/// Why the interior-point iteration stopped without a usable iterate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum IpmFailure {
    NotPositiveDefinite,
    NonFinite,
    MaxIterations,
    MaxTime,
    /// The first attempt gave up for a restart from the other start (never leaves
    /// `Ipm::solve_with_restart`).
    Restart,
}

/// How the iteration stopped at a usable iterate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum IpmStop {
    /// Every test at the tolerance.
    Converged,
    /// The factorization broke down at an iterate within the acceptable tolerance.
    Inaccurate,
    /// A limit stopped it at an iterate within the acceptable tolerance.
    Limit(QpLimit),
}

/// How and after how many iterations the method stopped, or why it failed.
type IpmResult = std::result::Result<(IpmStop, u32), (IpmFailure, u32)>;

/// One solve as a [`Kernel`] for the instruction-set dispatcher.
struct IpmRun<'a, const W: usize> {
    ipm: &'a mut Ipm<W>,
    dx0: &'a [f64],
    settings: &'a QpSettings,
    deadline: Deadline,
}

impl<const W: usize> Kernel for IpmRun<'_, W> {
    type Output = IpmResult;
    #[inline(always)]
    fn run(self) -> IpmResult {
        self.ipm.solve_with_restart(self.dx0, self.settings, self.deadline)
    }
}

/// The first attempt, from the input Hessian's scale, gets at most this many iterations; the
/// rest of the limit goes to the restart from the cost's scale (docs/decisions.md, "The
/// structured path starts in the input weight's units").
const FIRST_START_ITERATIONS: u32 = 25;

/// One attempt of the interior-point method.
#[derive(Clone, Copy, Debug)]
struct Attempt {
    /// The multipliers start at `lambda_j = start_scale / s_j` (module docs, "Start and scale").
    start_scale: f64,
    max_iterations: u32,
    /// Whether to give up with [`IpmFailure::Restart`] instead of taking a centring step,
    /// failing, or stopping at the limit.
    restartable: bool,
}

/// A padded row: every matrix row and every stage vector of the method is one of these, its
/// `n` (or `m`) entries first and zeros after, with the width `W` a compile-time constant (8,
/// 16, 24 or 32, the smallest that holds `max(n, m)`). The row operations then compile to a
/// fixed sequence of vector instructions with no loop or bounds check around them: at these
/// sizes those, not the arithmetic, are what costs.
type Row<const W: usize> = [f64; W];

/// Every complementarity product stays within a factor `1 / CENTRALITY` of their mean
/// (module docs, "Centrality"; measured in docs/decisions.md).
const CENTRALITY: f64 = 0.01;
/// At most this many shortenings of a step by 0.8 to keep it centred (0.8^30 = 1e-3).
const MAX_BACKTRACKS: usize = 30;

/// The widths the structured path is compiled for.
const WIDTHS: [usize; 4] = [8, 16, 24, 32];
const _: () = assert!(WIDTHS[WIDTHS.len() - 1] == STRUCTURED_MAX_WIDTH, "the widest kernel bounds what is supported");

/// The interior-point iterates, residuals and Riccati factors for rows of width `W`, all sized
/// at construction.
struct Ipm<const W: usize> {
    n: usize,
    m: usize,
    horizon: usize,
    bounds: Vec<Bound>,
    /// Problem data: dynamics (`n` rows per stage for `A` and for `B`), Hessian blocks (`n`,
    /// `m`, `n` rows), linear terms (one row per stage), bound right-hand sides.
    a: Vec<Row<W>>,
    b: Vec<Row<W>>,
    /// `A^T` (`n` rows per stage) and `B^T` (`m` rows per stage): products with a vector are
    /// then row additions, `A x = sum_i x_i A^T[i]`, instead of dot products whose horizontal
    /// sums cost more than the arithmetic at these sizes.
    at: Vec<Row<W>>,
    bt: Vec<Row<W>>,
    d: Vec<Row<W>>,
    hq: Vec<Row<W>>,
    hr: Vec<Row<W>>,
    hqn: Vec<Row<W>>,
    hx: Vec<Row<W>>,
    hu: Vec<Row<W>>,
    rhs: Vec<f64>,
    /// The cost's scale `kappa`: the largest entry of the Hessian blocks (module docs).
    cost_scale: f64,
    /// The input Hessian's scale, `max |H_R|` (positive: `R` is positive definite).
    input_scale: f64,
    /// The residuals of the last iterate the solve tested.
    last_residuals: QpResiduals,
    /// Iterates: states (`N + 1` rows, `x_0` fixed), inputs, dynamics and bound multipliers, slacks.
    x: Vec<Row<W>>,
    u: Vec<Row<W>>,
    pi: Vec<Row<W>>,
    lam: Vec<f64>,
    s: Vec<f64>,
    /// Residuals: stationarity (states, inputs), dynamics, bounds.
    rd_x: Vec<Row<W>>,
    rd_u: Vec<Row<W>>,
    r_dyn: Vec<Row<W>>,
    r_p: Vec<f64>,
    r_c: Vec<f64>,
    /// The cost part `H w + h` of the gradient, from the residuals, reused by both solves.
    cost_x: Vec<Row<W>>,
    cost_u: Vec<Row<W>>,
    /// Barrier diagonals and Newton linear terms per variable.
    sig_x: Vec<Row<W>>,
    sig_u: Vec<Row<W>>,
    g_x: Vec<Row<W>>,
    g_u: Vec<Row<W>>,
    /// Riccati factors: `P_k` (`n` rows per stage), `L_k` (Cholesky of `Hu_k`, dense `m x m`),
    /// `K_k` and `G_k` (`m` rows per stage), `p_k`, `k_k`.
    p_mat: Vec<Row<W>>,
    chol: Vec<f64>,
    gain: Vec<Row<W>>,
    /// `K_k^T` (`n` rows per stage), for the forward pass.
    gain_t: Vec<Row<W>>,
    g_mat: Vec<Row<W>>,
    p_vec: Vec<Row<W>>,
    k_ff: Vec<Row<W>>,
    /// Scratch: `P A` (`n` rows), `B^T P`, `B^T P B` (`m` rows).
    pa: Vec<Row<W>>,
    btp: Vec<Row<W>>,
    bpb: Vec<Row<W>>,
    /// Newton step.
    dx: Vec<Row<W>>,
    du: Vec<Row<W>>,
    dpi: Vec<Row<W>>,
    ds: Vec<f64>,
    dlam: Vec<f64>,
    ds_aff: Vec<f64>,
    dlam_aff: Vec<f64>,
}

impl<const W: usize> Ipm<W> {
    fn new(ocp: &Ocp) -> Self {
        let (n, m, horizon) = (ocp.n, ocp.m, ocp.horizon);
        let bounds: Vec<Bound> = BoundRow::all(ocp)
            .map(|row| {
                let (var, sign) = match row {
                    BoundRow::InputUpper { k, j } => (Var::U { k, j }, 1.0),
                    BoundRow::InputLower { k, j } => (Var::U { k, j }, -1.0),
                    BoundRow::StateUpper { k, i } => (Var::X { k, i }, 1.0),
                    BoundRow::StateLower { k, i } => (Var::X { k, i }, -1.0),
                };
                Bound { row, var, sign }
            })
            .collect();
        let nb = bounds.len();
        let rows = |count: usize| vec![[0.0; W]; count];
        let z = |len: usize| vec![0.0; len];
        Self {
            n,
            m,
            horizon,
            bounds,
            a: rows(horizon * n),
            b: rows(horizon * n),
            at: rows(horizon * n),
            bt: rows(horizon * m),
            d: rows(horizon),
            hq: rows(n),
            hr: rows(m),
            hqn: rows(n),
            hx: rows(horizon + 1),
            hu: rows(horizon),
            rhs: z(nb),
            cost_scale: 1.0,
            input_scale: 1.0,
            last_residuals: QpResiduals::default(),
            x: rows(horizon + 1),
            u: rows(horizon),
            pi: rows(horizon),
            lam: z(nb),
            s: z(nb),
            rd_x: rows(horizon + 1),
            rd_u: rows(horizon),
            r_dyn: rows(horizon),
            r_p: z(nb),
            r_c: z(nb),
            cost_x: rows(horizon + 1),
            cost_u: rows(horizon),
            sig_x: rows(horizon + 1),
            sig_u: rows(horizon),
            g_x: rows(horizon + 1),
            g_u: rows(horizon),
            p_mat: rows((horizon + 1) * n),
            chol: z(horizon * m * m),
            gain: rows(horizon * m),
            gain_t: rows(horizon * n),
            g_mat: rows(horizon * m),
            p_vec: rows(horizon + 1),
            k_ff: rows(horizon),
            pa: rows(n),
            btp: rows(m),
            bpb: rows(m),
            dx: rows(horizon + 1),
            du: rows(horizon),
            dpi: rows(horizon),
            ds: z(nb),
            dlam: z(nb),
            ds_aff: z(nb),
            dlam_aff: z(nb),
        }
    }

    #[inline(always)]
    fn value(&self, var: Var) -> f64 {
        match var {
            Var::U { k, j } => self.u[k][j],
            Var::X { k, i } => self.x[k][i],
        }
    }

    #[inline(always)]
    fn step_value(&self, var: Var) -> f64 {
        match var {
            Var::U { k, j } => self.du[k][j],
            Var::X { k, i } => self.dx[k][i],
        }
    }

    /// Copies the QP data of one linearization (everything but `dx_0`) into padded rows.
    fn load(&mut self, ocp: &Ocp, lin: &Linearization<'_>) {
        let (n, m, horizon) = (self.n, self.m, self.horizon);
        let rows = |dst: &mut [Row<W>], src: &[f64], width: usize, scale: f64| {
            for (row, values) in dst.iter_mut().zip(src.chunks_exact(width)) {
                for (o, &v) in row.iter_mut().zip(values) {
                    *o = scale * v;
                }
            }
        };
        rows(&mut self.a, &lin.a[..horizon * n * n], n, 1.0);
        rows(&mut self.b, &lin.b[..horizon * n * m], m, 1.0);
        rows(&mut self.d, &lin.defects[..horizon * n], n, 1.0);
        for k in 0..horizon {
            for p in 0..n {
                for i in 0..n {
                    self.at[k * n + i][p] = lin.a[(k * n + p) * n + i];
                }
                for j in 0..m {
                    self.bt[k * m + j][p] = lin.b[(k * n + p) * m + j];
                }
            }
        }
        rows(&mut self.hq, &ocp.q, n, 2.0);
        rows(&mut self.hr, &ocp.r, m, 2.0);
        rows(&mut self.hqn, &ocp.q_terminal, n, 2.0);
        // Positive, since R is positive definite.
        self.cost_scale = max_abs(self.hq.iter().chain(&self.hr).chain(&self.hqn).flatten());
        self.input_scale = max_abs(self.hr.iter().flatten());
        for k in 0..=horizon {
            let w = if k == horizon { &self.hqn } else { &self.hq };
            for i in 0..n {
                self.hx[k][i] = (0..n).map(|j| w[i][j] * (lin.xb[k * n + j] - lin.x_ref[k * n + j])).sum::<f64>();
            }
            if k < horizon {
                for i in 0..m {
                    self.hu[k][i] =
                        (0..m).map(|j| self.hr[i][j] * (lin.ub[k * m + j] - lin.u_ref[k * m + j])).sum::<f64>();
                }
            }
        }
        for (rhs, bound) in self.rhs.iter_mut().zip(&self.bounds) {
            *rhs = bound.row.rhs(ocp, lin);
        }
    }

    /// The first non-finite entry of the linear cost and the bound right-hand sides of the last
    /// `load`, if any.
    fn first_non_finite(&self) -> Option<NonFinite> {
        let cost = self.hx.iter().chain(&self.hu).flatten().position(|v| !v.is_finite());
        let bounds = self.rhs.iter().position(|v| !v.is_finite());
        cost.map(|index| NonFinite { what: "QP linear cost", index })
            .or(bounds.map(|index| NonFinite { what: "QP bounds", index }))
    }

    /// The solution of the last successful solve as dense steps.
    fn write_step(&self, dx: &mut [f64], du: &mut [f64]) {
        for (row, x) in dx.chunks_exact_mut(self.n).zip(&self.x) {
            row.copy_from_slice(&x[..self.n]);
        }
        for (row, u) in du.chunks_exact_mut(self.m).zip(&self.u) {
            row.copy_from_slice(&u[..self.m]);
        }
    }

    /// Runs the interior-point method from a cold start, compiled for the active instruction
    /// set (the loops are plain multiplies and adds in a fixed order, so every path gives the
    /// same bits); on success the iterates hold the solution. Returns the iteration count.
    fn solve(&mut self, dx0: &[f64], settings: &QpSettings, deadline: Deadline) -> IpmResult {
        run_on(active_path(), IpmRun { ipm: self, dx0, settings, deadline })
    }

    /// The method from the input Hessian's scale; when that attempt leaves the central path's
    /// neighbourhood (it would need a centring step), breaks down or has not converged after
    /// [`FIRST_START_ITERATIONS`], again from the cost's scale with what is left of the
    /// iteration limit. The iteration count is that of both attempts. Without room for a restart
    /// (a limit of at most [`FIRST_START_ITERATIONS`]) or when the two starts coincide, one
    /// attempt from the input scale.
    #[inline(always)]
    fn solve_with_restart(&mut self, dx0: &[f64], settings: &QpSettings, deadline: Deadline) -> IpmResult {
        let limit = settings.max_iterations;
        // The same start twice would give the same iterates.
        let restartable = limit > FIRST_START_ITERATIONS && self.input_scale != self.cost_scale;
        let first = Attempt {
            start_scale: self.input_scale,
            max_iterations: if restartable { FIRST_START_ITERATIONS } else { limit },
            restartable,
        };
        let used = match self.solve_inner(dx0, settings, deadline, first) {
            Err((IpmFailure::Restart, used)) => used,
            done => return done,
        };
        let second = Attempt { start_scale: self.cost_scale, max_iterations: limit - used, restartable: false };
        match self.solve_inner(dx0, settings, deadline, second) {
            Ok((stop, iterations)) => Ok((stop, used + iterations)),
            Err((why, iterations)) => Err((why, used + iterations)),
        }
    }

    /// One attempt of the method.
    #[inline(always)]
    fn solve_inner(&mut self, dx0: &[f64], settings: &QpSettings, deadline: Deadline, attempt: Attempt) -> IpmResult {
        let Attempt { start_scale, max_iterations, restartable } = attempt;
        let n = self.n;
        for row in self.x.iter_mut().chain(&mut self.u).chain(&mut self.pi) {
            *row = [0.0; W];
        }
        self.x[0][..n].copy_from_slice(dx0);
        // A centred start in the cost's units (module docs, "Start and scale"): every
        // complementarity product `s_j lambda_j` starts at the same scale.
        let kappa = self.cost_scale;
        for r in 0..self.bounds.len() {
            let slack = self.rhs[r] - self.bounds[r].sign * self.value(self.bounds[r].var);
            self.s[r] = slack.max(1.0);
            self.lam[r] = start_scale / self.s[r];
        }
        let tol = settings.tolerance;
        // An active bound with a multiplier `lambda` sits `mu / lambda` from its limit, so a
        // complementarity of `tol` can leave the inputs far from the solution: ask for `tol^2`
        // (the last iterations converge quadratically, so this costs about two of them), down to
        // 1e-14, below which the barrier terms `lambda / s` swamp the factorization; both in
        // units of the cost scale. Measured on the quadrotor (docs/decisions.md): `tol` alone
        // leaves 1e-4 N, `tol^2` 3e-9 N.
        let mu_tol = (tol * tol).max(1e-14) * kappa;
        let acceptable_tol = ACCEPTABLE_FACTOR * tol;
        let nb = self.bounds.len().max(1) as f64;
        let mut iteration = 0;
        loop {
            let (stat, dyn_res, prim, mu) = self.residuals();
            self.last_residuals = QpResiduals { primal: dyn_res.max(prim), dual: stat, gap: mu / kappa };
            if !(stat.is_finite() && dyn_res.is_finite() && prim.is_finite() && mu.is_finite()) {
                let why = if restartable { IpmFailure::Restart } else { IpmFailure::NonFinite };
                return Err((why, iteration));
            }
            let converged = stat <= tol && dyn_res <= tol && prim <= tol;
            if converged && mu <= mu_tol {
                return Ok((IpmStop::Converged, iteration));
            }
            // Usable when stopped early: primal feasible and stationary to the acceptable
            // tolerance, complementary to the tolerance.
            let acceptable =
                stat <= acceptable_tol && dyn_res <= acceptable_tol && prim <= acceptable_tol && mu <= tol * kappa;
            if iteration == max_iterations {
                return if restartable {
                    Err((IpmFailure::Restart, iteration))
                } else if acceptable {
                    Ok((IpmStop::Limit(QpLimit::Iterations), iteration))
                } else {
                    Err((IpmFailure::MaxIterations, iteration))
                };
            }
            if deadline.passed() {
                return if acceptable {
                    Ok((IpmStop::Limit(QpLimit::Time), iteration))
                } else {
                    Err((IpmFailure::MaxTime, iteration))
                };
            }
            self.barrier_diagonal();
            if !self.factorize() {
                return match (converged && mu <= tol * kappa, acceptable) {
                    (true, _) => Ok((IpmStop::Converged, iteration)),
                    (false, true) => Ok((IpmStop::Inaccurate, iteration)),
                    (false, false) if restartable => Err((IpmFailure::Restart, iteration)),
                    (false, false) => Err((IpmFailure::NotPositiveDefinite, iteration)),
                };
            }
            // Predictor: the affine-scaling direction.
            for r in 0..self.bounds.len() {
                self.r_c[r] = self.s[r] * self.lam[r];
            }
            self.newton_direction();
            let alpha_aff = self.max_step();
            let mu_aff = (0..self.bounds.len())
                .map(|r| (self.s[r] + alpha_aff * self.ds[r]) * (self.lam[r] + alpha_aff * self.dlam[r]))
                .sum::<f64>()
                / nb;
            let sigma = if mu > 0.0 { (mu_aff / mu).clamp(0.0, 1.0).powi(3) } else { 0.0 };
            // Corrector: centering plus the second-order term of the predictor.
            self.ds_aff.copy_from_slice(&self.ds);
            self.dlam_aff.copy_from_slice(&self.dlam);
            for r in 0..self.bounds.len() {
                self.r_c[r] = self.s[r] * self.lam[r] + self.ds_aff[r] * self.dlam_aff[r] - sigma * mu;
            }
            self.newton_direction();
            // Mehrotra's step keeps `s, lambda > 0` but not the products centred, and without
            // that the iteration can cycle between the two bounds of an input with the
            // complementarity stuck (module docs, "Centrality"): the step is shortened until
            // every product lies within a factor `1 / CENTRALITY` of their mean.
            let (mut alpha, centred) = self.centred_step();
            if !centred && restartable {
                return Err((IpmFailure::Restart, iteration));
            }
            if !centred {
                // No step along the corrector stays centred: the iterate has left the
                // neighbourhood, and tiny steps would keep it there. Take a pure centring step
                // instead (Newton towards `s_j lambda_j = mu` for every product), which moves
                // the products back together and still reduces the residuals by `1 - alpha`.
                for r in 0..self.bounds.len() {
                    self.r_c[r] = self.s[r] * self.lam[r] - mu;
                }
                self.newton_direction();
                alpha = self.centred_step().0;
            }
            for (v, dv) in self.x.iter_mut().zip(&self.dx) {
                axpy(v, alpha, dv);
            }
            for (v, dv) in self.u.iter_mut().zip(&self.du) {
                axpy(v, alpha, dv);
            }
            for (v, dv) in self.pi.iter_mut().zip(&self.dpi) {
                axpy(v, alpha, dv);
            }
            for r in 0..self.bounds.len() {
                self.s[r] += alpha * self.ds[r];
                self.lam[r] += alpha * self.dlam[r];
            }
            iteration += 1;
        }
    }

    /// Writes the residuals and returns their max norms relative to the size of the terms that
    /// make them up (stationarity, dynamics, bounds; at least 1, so tiny problems are held to the
    /// absolute tolerance) and the mean complementarity. Relative, because a stationarity row
    /// whose terms are 1e6 cannot get below 1e-10 in double precision. Also leaves the cost
    /// part of the gradient, `H w + h`, in `cost_x`, `cost_u`.
    #[inline(always)]
    fn residuals(&mut self) -> (f64, f64, f64, f64) {
        let (n, m, horizon) = (self.n, self.m, self.horizon);
        let (mut cost_scale, mut dyn_scale) = (self.cost_scale, self.cost_scale);
        for k in 0..=horizon {
            let w = if k == horizon { &self.hqn[..] } else { &self.hq[..] };
            let mut cost = self.hx[k];
            mat_tvec_add(w, &self.x[k], n, &mut cost);
            // The dynamics terms A^T pi_{k+1} - pi_k.
            let mut adjoint = [0.0; W];
            if k < horizon {
                mat_tvec_add(&self.a[k * n..(k + 1) * n], &self.pi[k], n, &mut adjoint);
            }
            if k > 0 {
                axpy(&mut adjoint, -1.0, &self.pi[k - 1]);
                cost_scale = cost_scale.max(max_abs(cost.iter()));
                dyn_scale = dyn_scale.max(max_abs(adjoint.iter()));
            }
            self.cost_x[k] = cost;
            axpy(&mut adjoint, 1.0, &cost);
            self.rd_x[k] = adjoint;
            if k < horizon {
                let mut cost = self.hu[k];
                mat_tvec_add(&self.hr, &self.u[k], m, &mut cost);
                let mut adjoint = [0.0; W];
                mat_tvec_add(&self.b[k * n..(k + 1) * n], &self.pi[k], n, &mut adjoint);
                cost_scale = cost_scale.max(max_abs(cost.iter()));
                dyn_scale = dyn_scale.max(max_abs(adjoint.iter()));
                self.cost_u[k] = cost;
                axpy(&mut adjoint, 1.0, &cost);
                self.rd_u[k] = adjoint;
            }
        }
        let (mut complementarity, mut bound_scale, mut rhs_scale) = (0.0, 0.0f64, 1.0f64);
        for r in 0..self.bounds.len() {
            let Bound { var, sign, .. } = self.bounds[r];
            match var {
                Var::U { k, j } => self.rd_u[k][j] += sign * self.lam[r],
                Var::X { k, i } => self.rd_x[k][i] += sign * self.lam[r],
            }
            bound_scale = bound_scale.max(self.lam[r].abs());
            rhs_scale = rhs_scale.max(self.rhs[r].abs());
            self.r_p[r] = sign * self.value(var) + self.s[r] - self.rhs[r];
            complementarity += self.s[r] * self.lam[r];
        }
        let mut state_scale = 1.0f64;
        for k in 0..horizon {
            let mut r = self.d[k];
            axpy(&mut r, -1.0, &self.x[k + 1]);
            state_scale = state_scale.max(max_abs(self.x[k + 1].iter())).max(max_abs(self.d[k].iter()));
            mat_tvec_add(&self.at[k * n..(k + 1) * n], &self.x[k], n, &mut r);
            mat_tvec_add(&self.bt[k * m..(k + 1) * m], &self.u[k], m, &mut r);
            self.r_dyn[k] = r;
        }
        // x_0 is fixed: its stationarity row has no meaning.
        let stat =
            max_abs(self.rd_x[1..].iter().chain(&self.rd_u).flatten()) / cost_scale.max(dyn_scale).max(bound_scale);
        let dyn_res = max_abs(self.r_dyn.iter().flatten()) / state_scale;
        let prim = max_abs(self.r_p.iter()) / rhs_scale;
        let mu = if self.bounds.is_empty() { 0.0 } else { complementarity / self.bounds.len() as f64 };
        (stat, dyn_res, prim, mu)
    }

    /// The barrier terms `lambda_j / s_j`, summed per variable.
    #[inline(always)]
    fn barrier_diagonal(&mut self) {
        for row in self.sig_x.iter_mut().chain(&mut self.sig_u) {
            *row = [0.0; W];
        }
        for r in 0..self.bounds.len() {
            let sigma = self.lam[r] / self.s[r];
            match self.bounds[r].var {
                Var::U { k, j } => self.sig_u[k][j] += sigma,
                Var::X { k, i } => self.sig_x[k][i] += sigma,
            }
        }
    }

    /// The matrix part of the backward Riccati recursion; false if some `Hu_k` is not positive
    /// definite. Every product is a sequence of whole-row additions.
    #[inline(always)]
    fn factorize(&mut self) -> bool {
        let (n, m, horizon) = (self.n, self.m, self.horizon);
        for i in 0..n {
            self.p_mat[horizon * n + i] = self.hqn[i];
            self.p_mat[horizon * n + i][i] += self.sig_x[horizon][i];
        }
        for k in (0..horizon).rev() {
            let (head, tail) = self.p_mat.split_at_mut((k + 1) * n);
            let p_next = &tail[..n];
            let p_k = &mut head[k * n..(k + 1) * n];
            let (a, b) = (&self.a[k * n..(k + 1) * n], &self.b[k * n..(k + 1) * n]);
            let bt = &self.bt[k * m..(k + 1) * m];
            // PA = P A, and B^T P from the rows of B^T (P is symmetric: its rows are its
            // columns), which takes m rather than n row sums.
            mat_mul(p_next, a, n, n, &mut self.pa);
            mat_mul(bt, p_next, m, n, &mut self.btp);
            // Hu = H_R + Sigma_u + (B^T P) B, G = (B^T P) A.
            mat_mul(&self.btp, b, m, n, &mut self.bpb);
            for (row, hr) in self.bpb[..m].iter_mut().zip(&self.hr) {
                axpy(row, 1.0, hr);
            }
            let chol = &mut self.chol[k * m * m..(k + 1) * m * m];
            for i in 0..m {
                chol[i * m..(i + 1) * m].copy_from_slice(&self.bpb[i][..m]);
                chol[i * m + i] += self.sig_u[k][i];
            }
            let g = &mut self.g_mat[k * m..(k + 1) * m];
            mat_mul(&self.btp, a, m, n, g);
            if !cholesky(chol, m) {
                return false;
            }
            // K = -Hu^-1 G: both triangular solves on whole rows of G.
            let gain = &mut self.gain[k * m..(k + 1) * m];
            for (o, row) in gain.iter_mut().zip(g.iter()) {
                *o = [0.0; W];
                axpy(o, -1.0, row);
            }
            cholesky_solve_rows(chol, m, gain);
            let gain_t = &mut self.gain_t[k * n..(k + 1) * n];
            for (l, row) in gain_t.iter_mut().enumerate() {
                *row = [0.0; W];
                for (i, g_row) in gain.iter().enumerate() {
                    row[i] = g_row[l];
                }
            }
            // P_k = H_Q + Sigma_x + A^T P A + G^T K, symmetrized.
            p_k.copy_from_slice(&self.hq[..n]);
            for i in 0..n {
                p_k[i][i] += self.sig_x[k][i];
            }
            mat_tmul_add(a, &self.pa, n, n, p_k);
            mat_tmul_add(g, gain, m, n, p_k);
            for i in 0..n {
                for j in 0..i {
                    let v = 0.5 * (p_k[i][j] + p_k[j][i]);
                    p_k[i][j] = v;
                    p_k[j][i] = v;
                }
            }
        }
        true
    }

    /// The Newton direction for the current `r_c` (residuals and factors must be current):
    /// linear terms, the vector part of the recursion, the forward pass, then `ds`, `dlambda`.
    #[inline(always)]
    fn newton_direction(&mut self) {
        let (n, m, horizon) = (self.n, self.m, self.horizon);
        // g = H w + h + C^T lambda + C^T S^-1 (Lambda r_p - r_c).
        self.g_x.copy_from_slice(&self.cost_x);
        self.g_u.copy_from_slice(&self.cost_u);
        for r in 0..self.bounds.len() {
            let Bound { var, sign, .. } = self.bounds[r];
            let term = sign * (self.lam[r] + (self.lam[r] * self.r_p[r] - self.r_c[r]) / self.s[r]);
            match var {
                Var::U { k, j } => self.g_u[k][j] += term,
                Var::X { k, i } => self.g_x[k][i] += term,
            }
        }
        // Backward: v = P r_dyn + p, k = -Hu^-1 (g_u + B^T v), p = g_x + A^T v + G^T k.
        self.p_vec[horizon] = self.g_x[horizon];
        for k in (0..horizon).rev() {
            let p_next = &self.p_mat[(k + 1) * n..(k + 2) * n];
            let (a, b) = (&self.a[k * n..(k + 1) * n], &self.b[k * n..(k + 1) * n]);
            let mut v = self.p_vec[k + 1];
            mat_tvec_add(p_next, &self.r_dyn[k], n, &mut v);
            let mut kff = self.g_u[k];
            mat_tvec_add(b, &v, n, &mut kff);
            for e in kff.iter_mut() {
                *e = -*e;
            }
            cholesky_solve(&self.chol[k * m * m..(k + 1) * m * m], m, &mut kff[..m]);
            self.k_ff[k] = kff;
            let mut p = self.g_x[k];
            mat_tvec_add(a, &v, n, &mut p);
            mat_tvec_add(&self.g_mat[k * m..(k + 1) * m], &kff, m, &mut p);
            self.p_vec[k] = p;
        }
        // Forward: du = K dx + k, dx+ = A dx + B du + r_dyn, pi+ = P dx+ + p (as row
        // additions with the transposes; P is symmetric).
        self.dx[0] = [0.0; W];
        for k in 0..horizon {
            let (at, bt) = (&self.at[k * n..(k + 1) * n], &self.bt[k * m..(k + 1) * m]);
            let dx_k = self.dx[k];
            let mut du = self.k_ff[k];
            mat_tvec_add(&self.gain_t[k * n..(k + 1) * n], &dx_k, n, &mut du);
            let mut next = self.r_dyn[k];
            mat_tvec_add(at, &dx_k, n, &mut next);
            mat_tvec_add(bt, &du, m, &mut next);
            let mut dpi = self.p_vec[k + 1];
            mat_tvec_add(&self.p_mat[(k + 1) * n..(k + 2) * n], &next, n, &mut dpi);
            axpy(&mut dpi, -1.0, &self.pi[k]);
            self.du[k] = du;
            self.dx[k + 1] = next;
            self.dpi[k] = dpi;
        }
        for r in 0..self.bounds.len() {
            let Bound { var, sign, .. } = self.bounds[r];
            self.ds[r] = -self.r_p[r] - sign * self.step_value(var);
            self.dlam[r] = (-self.r_c[r] - self.lam[r] * self.ds[r]) / self.s[r];
        }
    }

    /// The step along the current direction: the largest in `(0, 1]` that keeps `s, lambda`
    /// interior (times 0.995), shortened by 0.8 until [`Self::centred_after`] holds, at most
    /// [`MAX_BACKTRACKS`] times; and whether it does.
    #[inline(always)]
    fn centred_step(&self) -> (f64, bool) {
        let mut alpha = (0.995 * self.max_step()).min(1.0);
        for _ in 0..MAX_BACKTRACKS {
            if self.centred_after(alpha) {
                return (alpha, true);
            }
            alpha *= 0.8;
        }
        (alpha, false)
    }

    /// Whether after a step `alpha` every complementarity product is within a factor
    /// `1 / CENTRALITY` of their mean.
    #[inline(always)]
    fn centred_after(&self, alpha: f64) -> bool {
        let (mut sum, mut lo, mut hi) = (0.0, f64::INFINITY, 0.0f64);
        for r in 0..self.bounds.len() {
            let p = (self.s[r] + alpha * self.ds[r]) * (self.lam[r] + alpha * self.dlam[r]);
            sum += p;
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let mean = sum / self.bounds.len().max(1) as f64;
        lo >= CENTRALITY * mean && hi * CENTRALITY <= mean
    }

    /// The largest step in `[0, 1]` that keeps `s` and `lambda` nonnegative.
    #[inline(always)]
    fn max_step(&self) -> f64 {
        let mut alpha = 1.0f64;
        for r in 0..self.bounds.len() {
            if self.ds[r] < 0.0 {
                alpha = alpha.min(-self.s[r] / self.ds[r]);
            }
            if self.dlam[r] < 0.0 {
                alpha = alpha.min(-self.lam[r] / self.dlam[r]);
            }
        }
        alpha
    }
}

/// `c += v * b`, one fixed sequence of vector operations.
#[inline(always)]
fn axpy<const W: usize>(c: &mut Row<W>, v: f64, b: &Row<W>) {
    for l in 0..W {
        c[l] += v * b[l];
    }
}

/// `c[i] = sum_{l < inner} a[i][l] b[l]` for the first `rows` rows.
#[inline(always)]
fn mat_mul<const W: usize>(a: &[Row<W>], b: &[Row<W>], rows: usize, inner: usize, c: &mut [Row<W>]) {
    for (c_row, a_row) in c[..rows].iter_mut().zip(a) {
        let mut acc = [0.0; W];
        for (&coefficient, b_row) in a_row[..inner].iter().zip(b) {
            axpy(&mut acc, coefficient, b_row);
        }
        *c_row = acc;
    }
}

/// `c[i] += sum_{l < inner} a[l][i] b[l]` for the first `rows` rows (`c += a^T b`).
#[inline(always)]
fn mat_tmul_add<const W: usize>(a: &[Row<W>], b: &[Row<W>], inner: usize, rows: usize, c: &mut [Row<W>]) {
    for (i, c_row) in c[..rows].iter_mut().enumerate() {
        let mut acc = *c_row;
        for (a_row, b_row) in a[..inner].iter().zip(b) {
            axpy(&mut acc, a_row[i], b_row);
        }
        *c_row = acc;
    }
}

/// `y += sum_{i < rows} x[i] a[i]` (`y += a^T x`).
#[inline(always)]
fn mat_tvec_add<const W: usize>(a: &[Row<W>], x: &Row<W>, rows: usize, y: &mut Row<W>) {
    let mut acc = *y;
    for (a_row, &xi) in a[..rows].iter().zip(x) {
        axpy(&mut acc, xi, a_row);
    }
    *y = acc;
}

/// Solves `L L^T Y = Y0` in place for the `m` rows of `Y0`.
#[inline(always)]
fn cholesky_solve_rows<const W: usize>(l: &[f64], m: usize, rows: &mut [Row<W>]) {
    for i in 0..m {
        let mut row = rows[i];
        for j in 0..i {
            axpy(&mut row, -l[i * m + j], &rows[j]);
        }
        let inv = 1.0 / l[i * m + i];
        row.iter_mut().for_each(|v| *v *= inv);
        rows[i] = row;
    }
    for i in (0..m).rev() {
        let mut row = rows[i];
        for j in i + 1..m {
            axpy(&mut row, -l[j * m + i], &rows[j]);
        }
        let inv = 1.0 / l[i * m + i];
        row.iter_mut().for_each(|v| *v *= inv);
        rows[i] = row;
    }
}

/// The largest absolute value, NaN if any value is NaN (a plain `max` would skip it).
#[inline(always)]
fn max_abs<'a>(values: impl Iterator<Item = &'a f64>) -> f64 {
    values.fold(0.0, |acc, v| if v.abs() <= acc { acc } else { v.abs() })
}

/// The method at the width the problem needs.
enum AnyIpm {
    W8(Ipm<8>),
    W16(Ipm<16>),
    W24(Ipm<24>),
    W32(Ipm<32>),
}

/// Calls the same method on whichever width is in use.
macro_rules! with_ipm {
    ($any:expr, $ipm:ident => $body:expr) => {
        match $any {
            AnyIpm::W8($ipm) => $body,
            AnyIpm::W16($ipm) => $body,
            AnyIpm::W24($ipm) => $body,
            AnyIpm::W32($ipm) => $body,
        }
    };
}

impl AnyIpm {
    /// `None` when `max(n, m)` exceeds the widest row.
    fn new(ocp: &Ocp) -> Option<Self> {
        match WIDTHS.into_iter().find(|&w| w >= ocp.n.max(ocp.m))? {
            8 => Some(AnyIpm::W8(Ipm::new(ocp))),
            16 => Some(AnyIpm::W16(Ipm::new(ocp))),
            24 => Some(AnyIpm::W24(Ipm::new(ocp))),
            _ => Some(AnyIpm::W32(Ipm::new(ocp))),
        }
    }
}

/// In-place Cholesky factorization `M = L L^T` of a row-major `m x m` matrix (lower triangle);
/// false if `M` is not numerically positive definite.
#[inline(always)]
fn cholesky(mat: &mut [f64], m: usize) -> bool {
    for j in 0..m {
        let mut diag = mat[j * m + j];
        for l in 0..j {
            diag -= mat[j * m + l] * mat[j * m + l];
        }
        if !(diag > 0.0) || !diag.is_finite() {
            return false;
        }
        let diag = diag.sqrt();
        mat[j * m + j] = diag;
        for i in j + 1..m {
            let mut v = mat[i * m + j];
            for l in 0..j {
                v -= mat[i * m + l] * mat[j * m + l];
            }
            mat[i * m + j] = v / diag;
        }
    }
    true
}

/// Solves `L L^T y = rhs` in place with the factor of [`cholesky`].
#[inline(always)]
fn cholesky_solve(l: &[f64], m: usize, rhs: &mut [f64]) {
    for i in 0..m {
        let mut v = rhs[i];
        for j in 0..i {
            v -= l[i * m + j] * rhs[j];
        }
        rhs[i] = v / l[i * m + i];
    }
    for i in (0..m).rev() {
        let mut v = rhs[i];
        for j in i + 1..m {
            v -= l[j * m + i] * rhs[j];
        }
        rhs[i] = v / l[i * m + i];
    }
}

/// The structured QP backend: the Riccati interior-point method, with Clarabel's sparse QP as
/// the fallback for the steps it cannot solve.
pub(crate) struct RiccatiQp {
    ipm: AnyIpm,
    settings: QpSettings,
    fallback: SparseQp,
    /// Whether the fallback's Clarabel solver exists (built at the first `build`, so that a
    /// later fallback does not allocate).
    fallback_ready: bool,
    /// Whether the last solution came from the fallback.
    used_fallback: bool,
    /// Steps the fallback solved, for the solver's report.
    fallbacks: u64,
}

impl RiccatiQp {
    /// The backend for `ocp`, which must have only input and hard state boxes.
    pub(crate) fn new(ocp: &Ocp, settings: QpSettings) -> Result<Self> {
        settings.validate()?;
        let ipm = AnyIpm::new(ocp).ok_or_else(|| {
            MpcError::from(InvalidSetting::new("qp_form", "the Riccati form takes at most 32 states and 32 inputs"))
        })?;
        Ok(Self {
            ipm,
            settings,
            fallback: SparseQp::new(ocp, 0, settings)?,
            fallback_ready: false,
            used_fallback: false,
            fallbacks: 0,
        })
    }
}

impl QpBackend for RiccatiQp {
    fn form(&self) -> QpForm {
        QpForm::Riccati
    }

    fn build(&mut self, ocp: &Ocp, lin: &Linearization<'_>) -> Result<()> {
        check_finite("QP dynamics", lin.a)?;
        check_finite("QP dynamics", lin.b)?;
        check_finite("QP defects", lin.defects)?;
        if let Some(bad) = with_ipm!(&mut self.ipm, ipm => {
            ipm.load(ocp, lin);
            ipm.first_non_finite()
        }) {
            return Err(MpcError::from(bad));
        }
        if !self.fallback_ready {
            self.fallback.build(ocp, lin)?;
            self.fallback_ready = true;
        }
        Ok(())
    }

    fn solve(&mut self, ocp: &Ocp, lin: &Linearization<'_>, dx0: &[f64], deadline: Deadline) -> QpOutcome {
        self.used_fallback = false;
        let settings = self.settings;
        // One deadline for the structured path and its hand-off (qp.rs, "Deadlines").
        let deadline = settings.deadline(deadline);
        match with_ipm!(&mut self.ipm, ipm => ipm.solve(dx0, &settings, deadline)) {
            Ok((stop, iterations)) => QpOutcome {
                residuals: Some(with_ipm!(&self.ipm, ipm => ipm.last_residuals)),
                inaccurate: stop == IpmStop::Inaccurate,
                at_limit: match stop {
                    IpmStop::Limit(limit) => Some(limit),
                    _ => None,
                },
                iterations,
                ..QpOutcome::default()
            },
            // At the deadline there is no time left for Clarabel: the step falls back, on this
            // form (no hand-off, so no `structured_failure`).
            Err((IpmFailure::MaxTime, iterations)) => QpOutcome::failed(QpFailure::MaxTime, iterations),
            Err((why, riccati_iterations)) => {
                self.used_fallback = true;
                self.fallbacks += 1;
                let outcome = match self.fallback.build(ocp, lin) {
                    Ok(()) => self.fallback.solve(ocp, lin, dx0, deadline),
                    Err(_) => QpOutcome::failed(QpFailure::Numerical, 0),
                };
                let structured_failure = Some(match why {
                    IpmFailure::NotPositiveDefinite => QpFailure::NotPositiveDefinite,
                    IpmFailure::NonFinite => QpFailure::NonFiniteStep,
                    // A restart that is not taken is the iteration limit of the first attempt.
                    IpmFailure::MaxIterations | IpmFailure::Restart => QpFailure::MaxIterations,
                    IpmFailure::MaxTime => QpFailure::MaxTime,
                });
                QpOutcome { iterations: riccati_iterations + outcome.iterations, structured_failure, ..outcome }
            }
        }
    }

    fn step(&self, lin: &Linearization<'_>, dx0: &[f64], dx: &mut [f64], du: &mut [f64], slacks: &mut [f64]) {
        if self.used_fallback {
            return self.fallback.step(lin, dx0, dx, du, slacks);
        }
        with_ipm!(&self.ipm, ipm => ipm.write_step(dx, du));
    }

    fn settings(&self) -> QpSettings {
        self.settings
    }

    fn set_settings(&mut self, settings: QpSettings) -> Result<()> {
        self.fallback.set_settings(settings)?;
        self.settings = settings;
        Ok(())
    }

    fn num_slacks(&self) -> usize {
        0
    }

    fn soft_components(&self) -> &[usize] {
        &[]
    }

    fn bound_duals(&self, f: &mut dyn FnMut(BoundRow, f64)) {
        if self.used_fallback {
            return self.fallback.bound_duals(f);
        }
        with_ipm!(&self.ipm, ipm => {
            for (bound, &dual) in ipm.bounds.iter().zip(&ipm.lam) {
                f(bound.row, dual);
            }
        });
    }

    fn structured_fallbacks(&self) -> u64 {
        self.fallbacks
    }
}
