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
//! **Termination.** Stationarity, dynamics and bound residuals (max norms, relative to the
//! largest term of each, or absolute when those are below 1) at most the tolerance, and the
//! mean complementarity `mu = s^T lambda / n_b` at most its square (an active bound with a
//! small multiplier sits `mu / lambda` from its limit). The method starts cold
//! (`w = 0`, `s = max(b - C w, 1)`, `lambda = 1`). A failed Cholesky factorization, a
//! non-finite value or the iteration limit is a failure of this path: the backend then solves
//! the same step with Clarabel's sparse QP, which also gives the authoritative verdict on
//! infeasible problems.

use metampc_core::simd::{Kernel, active_path, run_on};

use crate::error::{Result, check_finite};
use crate::ocp::Ocp;
use crate::qp::{BoundRow, Linearization, QpBackend, QpOutcome, QpSettings};
use crate::report::QpFailure;
use crate::rti::QpForm;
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

/// Why the interior-point iteration stopped without a solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum IpmFailure {
    NotPositiveDefinite,
    NonFinite,
    MaxIterations,
}

/// Iterations to convergence, or why and after how many the method stopped.
type IpmResult = std::result::Result<u32, (IpmFailure, u32)>;

/// One solve as a [`Kernel`] for the instruction-set dispatcher.
struct IpmRun<'a> {
    ipm: &'a mut Ipm,
    dx0: &'a [f64],
    settings: &'a QpSettings,
}

impl Kernel for IpmRun<'_> {
    type Output = IpmResult;
    #[inline(always)]
    fn run(self) -> IpmResult {
        self.ipm.solve_inner(self.dx0, self.settings)
    }
}

/// Width of the padded rows: every matrix row and every stage vector is stored with its length
/// rounded up to a multiple of this, zeros in the padding, so the inner loops run over whole
/// fixed-size blocks that the compiler turns into vector instructions (one AVX-512 register,
/// two AVX2 ones) without remainder loops.
const LANES: usize = 8;

/// `n` rounded up to whole blocks.
fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// The interior-point iterates, residuals and Riccati factors, all sized at construction. A
/// state row or vector has length `ln = padded(n)`, an input one `lm = padded(m)`.
struct Ipm {
    n: usize,
    m: usize,
    ln: usize,
    lm: usize,
    horizon: usize,
    bounds: Vec<Bound>,
    /// Problem data: dynamics (`n x ln`, `n x lm` per stage), Hessian blocks, linear terms,
    /// bound right-hand sides.
    a: Vec<f64>,
    b: Vec<f64>,
    d: Vec<f64>,
    hq: Vec<f64>,
    hr: Vec<f64>,
    hqn: Vec<f64>,
    hx: Vec<f64>,
    hu: Vec<f64>,
    rhs: Vec<f64>,
    /// Iterates: states `(N + 1) x ln` (`x_0` fixed), inputs, dynamics and bound multipliers, slacks.
    x: Vec<f64>,
    u: Vec<f64>,
    pi: Vec<f64>,
    lam: Vec<f64>,
    s: Vec<f64>,
    /// Residuals: stationarity (states, inputs), dynamics, bounds.
    rd_x: Vec<f64>,
    rd_u: Vec<f64>,
    r_dyn: Vec<f64>,
    r_p: Vec<f64>,
    r_c: Vec<f64>,
    /// The cost part `H w + h` of the gradient, from the residuals, reused by both solves.
    cost_x: Vec<f64>,
    cost_u: Vec<f64>,
    /// Barrier diagonals and Newton linear terms per variable.
    sig_x: Vec<f64>,
    sig_u: Vec<f64>,
    g_x: Vec<f64>,
    g_u: Vec<f64>,
    /// Riccati factors: `P_k` (`n x ln`), `L_k` (Cholesky of `Hu_k`, `m x m`), `K_k` and `G_k`
    /// (`m x ln`), `p_k`, `k_k`.
    p_mat: Vec<f64>,
    chol: Vec<f64>,
    gain: Vec<f64>,
    g_mat: Vec<f64>,
    p_vec: Vec<f64>,
    k_ff: Vec<f64>,
    /// Scratch: `P A` (`n x ln`), `P B` (`n x lm`), `B^T P B` (`m x lm`), a state and an input vector.
    pa: Vec<f64>,
    pb: Vec<f64>,
    bpb: Vec<f64>,
    tmp_n: Vec<f64>,
    tmp_m: Vec<f64>,
    /// Newton step.
    dx: Vec<f64>,
    du: Vec<f64>,
    dpi: Vec<f64>,
    ds: Vec<f64>,
    dlam: Vec<f64>,
    ds_aff: Vec<f64>,
    dlam_aff: Vec<f64>,
}

impl Ipm {
    fn new(ocp: &Ocp) -> Self {
        let (n, m, horizon) = (ocp.n, ocp.m, ocp.horizon);
        let (ln, lm) = (padded(n), padded(m));
        let mut bounds = Vec::new();
        for k in 0..horizon {
            for j in 0..m {
                if ocp.u_max[j].is_finite() {
                    bounds.push(Bound { row: BoundRow::InputUpper { k, j }, var: Var::U { k, j }, sign: 1.0 });
                }
                if ocp.u_min[j].is_finite() {
                    bounds.push(Bound { row: BoundRow::InputLower { k, j }, var: Var::U { k, j }, sign: -1.0 });
                }
            }
        }
        if let Some(bx) = &ocp.state_box {
            for k in 1..=horizon {
                for i in 0..n {
                    if bx.upper[i].is_finite() {
                        bounds.push(Bound { row: BoundRow::StateUpper { k, i }, var: Var::X { k, i }, sign: 1.0 });
                    }
                    if bx.lower[i].is_finite() {
                        bounds.push(Bound { row: BoundRow::StateLower { k, i }, var: Var::X { k, i }, sign: -1.0 });
                    }
                }
            }
        }
        let nb = bounds.len();
        let (xs, us) = ((horizon + 1) * ln, horizon * lm);
        let z = |len: usize| vec![0.0; len];
        Self {
            n,
            m,
            ln,
            lm,
            horizon,
            bounds,
            a: z(horizon * n * ln),
            b: z(horizon * n * lm),
            d: z(horizon * ln),
            hq: z(n * ln),
            hr: z(m * lm),
            hqn: z(n * ln),
            hx: z(xs),
            hu: z(us),
            rhs: z(nb),
            x: z(xs),
            u: z(us),
            pi: z(horizon * ln),
            lam: z(nb),
            s: z(nb),
            rd_x: z(xs),
            rd_u: z(us),
            r_dyn: z(horizon * ln),
            r_p: z(nb),
            r_c: z(nb),
            cost_x: z(xs),
            cost_u: z(us),
            sig_x: z(xs),
            sig_u: z(us),
            g_x: z(xs),
            g_u: z(us),
            p_mat: z((horizon + 1) * n * ln),
            chol: z(horizon * m * m),
            gain: z(horizon * m * ln),
            g_mat: z(horizon * m * ln),
            p_vec: z(xs),
            k_ff: z(us),
            pa: z(n * ln),
            pb: z(n * lm),
            bpb: z(m * lm),
            tmp_n: z(ln),
            tmp_m: z(lm),
            dx: z(xs),
            du: z(us),
            dpi: z(horizon * ln),
            ds: z(nb),
            dlam: z(nb),
            ds_aff: z(nb),
            dlam_aff: z(nb),
        }
    }

    /// Flat index of a bound's variable in `x` or `u`, and whether it is an input.
    #[inline(always)]
    fn slot(&self, var: Var) -> (bool, usize) {
        match var {
            Var::U { k, j } => (true, k * self.lm + j),
            Var::X { k, i } => (false, k * self.ln + i),
        }
    }

    #[inline(always)]
    fn value(&self, var: Var) -> f64 {
        match self.slot(var) {
            (true, idx) => self.u[idx],
            (false, idx) => self.x[idx],
        }
    }

    #[inline(always)]
    fn step_value(&self, var: Var) -> f64 {
        match self.slot(var) {
            (true, idx) => self.du[idx],
            (false, idx) => self.dx[idx],
        }
    }

    /// Copies the QP data of one linearization (everything but `dx_0`) into the padded layout.
    fn load(&mut self, ocp: &Ocp, lin: &Linearization<'_>) {
        let (n, m, ln, lm, horizon) = (self.n, self.m, self.ln, self.lm, self.horizon);
        let rows = |dst: &mut [f64], src: &[f64], count: usize, width: usize, ld: usize, scale: f64| {
            for r in 0..count {
                for c in 0..width {
                    dst[r * ld + c] = scale * src[r * width + c];
                }
            }
        };
        rows(&mut self.a, &lin.a[..horizon * n * n], horizon * n, n, ln, 1.0);
        rows(&mut self.b, &lin.b[..horizon * n * m], horizon * n, m, lm, 1.0);
        rows(&mut self.d, &lin.defects[..horizon * n], horizon, n, ln, 1.0);
        rows(&mut self.hq, &ocp.q, n, n, ln, 2.0);
        rows(&mut self.hr, &ocp.r, m, m, lm, 2.0);
        rows(&mut self.hqn, &ocp.q_terminal, n, n, ln, 2.0);
        for k in 0..=horizon {
            let w = if k == horizon { &self.hqn } else { &self.hq };
            for i in 0..n {
                self.hx[k * ln + i] =
                    (0..n).map(|j| w[i * ln + j] * (lin.xb[k * n + j] - lin.x_ref[k * n + j])).sum::<f64>();
            }
            if k < horizon {
                for i in 0..m {
                    self.hu[k * lm + i] = (0..m)
                        .map(|j| self.hr[i * lm + j] * (lin.ub[k * m + j] - lin.u_ref[k * m + j]))
                        .sum::<f64>();
                }
            }
        }
        for (r, bound) in self.bounds.iter().enumerate() {
            self.rhs[r] = match bound.row {
                BoundRow::InputUpper { k, j } => ocp.u_max[j] - lin.ub[k * m + j],
                BoundRow::InputLower { k, j } => lin.ub[k * m + j] - ocp.u_min[j],
                BoundRow::StateUpper { k, i } => ocp.state_box.as_ref().map_or(0.0, |b| b.upper[i]) - lin.xb[k * n + i],
                BoundRow::StateLower { k, i } => lin.xb[k * n + i] - ocp.state_box.as_ref().map_or(0.0, |b| b.lower[i]),
            };
        }
    }

    /// Runs the interior-point method from a cold start, compiled for the active instruction
    /// set (the loops are plain multiplies and adds in a fixed order, so every path gives the
    /// same bits); on success the iterates hold the solution. Returns the iteration count.
    fn solve(&mut self, dx0: &[f64], settings: &QpSettings) -> IpmResult {
        run_on(active_path(), IpmRun { ipm: self, dx0, settings })
    }

    #[inline(always)]
    fn solve_inner(&mut self, dx0: &[f64], settings: &QpSettings) -> IpmResult {
        let n = self.n;
        self.x.fill(0.0);
        self.x[..n].copy_from_slice(dx0);
        self.u.fill(0.0);
        self.pi.fill(0.0);
        for r in 0..self.bounds.len() {
            let slack = self.rhs[r] - self.bounds[r].sign * self.value(self.bounds[r].var);
            self.s[r] = slack.max(1.0);
            self.lam[r] = 1.0;
        }
        let tol = settings.tolerance;
        // An active bound with a small multiplier sits `mu / lambda` from its limit, so a
        // complementarity of `tol` can leave the inputs far from the solution: ask for `tol^2`
        // (the last iterations converge quadratically, so this costs about two of them), down to
        // 1e-16, below which the barrier terms `lambda / s` swamp the factorization. Should the
        // refinement break down anyway, an iterate that meets `tol` everywhere is accepted.
        // Measured on the quadrotor (README): `tol` alone leaves 1e-4 N, `tol^2` 3e-9 N.
        let mu_tol = (tol * tol).max(1e-16);
        let nb = self.bounds.len().max(1) as f64;
        for iteration in 0..settings.max_iterations {
            let (stat, dyn_res, prim, mu) = self.residuals();
            if !(stat.is_finite() && dyn_res.is_finite() && prim.is_finite() && mu.is_finite()) {
                return Err((IpmFailure::NonFinite, iteration));
            }
            let converged = stat <= tol && dyn_res <= tol && prim <= tol;
            if converged && mu <= mu_tol {
                return Ok(iteration);
            }
            self.barrier_diagonal();
            if !self.factorize() {
                if converged && mu <= tol {
                    return Ok(iteration);
                }
                return Err((IpmFailure::NotPositiveDefinite, iteration));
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
            let alpha = (0.995 * self.max_step()).min(1.0);
            for (v, dv) in self.x.iter_mut().zip(&self.dx) {
                *v += alpha * dv;
            }
            for (v, dv) in self.u.iter_mut().zip(&self.du) {
                *v += alpha * dv;
            }
            for (v, dv) in self.pi.iter_mut().zip(&self.dpi) {
                *v += alpha * dv;
            }
            for r in 0..self.bounds.len() {
                self.s[r] += alpha * self.ds[r];
                self.lam[r] += alpha * self.dlam[r];
            }
        }
        let (stat, dyn_res, prim, mu) = self.residuals();
        if stat <= tol && dyn_res <= tol && prim <= tol && mu <= tol {
            return Ok(settings.max_iterations);
        }
        Err((IpmFailure::MaxIterations, settings.max_iterations))
    }

    /// Writes the residuals and returns their max norms relative to the size of the terms that
    /// make them up (stationarity, dynamics, bounds; at least 1, so tiny problems are held to the
    /// absolute tolerance) and the mean complementarity. Relative, because a stationarity row
    /// whose terms are 1e6 cannot get below 1e-10 in double precision. Also leaves the cost
    /// part of the gradient, `H w + h`, in `cost_x`, `cost_u`.
    #[inline(always)]
    fn residuals(&mut self) -> (f64, f64, f64, f64) {
        let (n, m, ln, lm, horizon) = (self.n, self.m, self.ln, self.lm, self.horizon);
        let (mut cost_scale, mut dyn_scale) = (1.0f64, 1.0f64);
        for k in 0..=horizon {
            let w = if k == horizon { &self.hqn } else { &self.hq };
            let cost = &mut self.cost_x[k * ln..(k + 1) * ln];
            cost.copy_from_slice(&self.hx[k * ln..(k + 1) * ln]);
            mat_vec_add(w, ln, &self.x[k * ln..(k + 1) * ln], n, cost);
            // The dynamics terms A^T pi_{k+1} - pi_k, in rd_x.
            let rd = &mut self.rd_x[k * ln..(k + 1) * ln];
            rd.fill(0.0);
            if k < horizon {
                mat_tvec_add(&self.a[k * n * ln..(k + 1) * n * ln], ln, &self.pi[k * ln..(k + 1) * ln], n, rd);
            }
            if k > 0 {
                for (o, &v) in rd.iter_mut().zip(&self.pi[(k - 1) * ln..k * ln]) {
                    *o -= v;
                }
                cost_scale = cost_scale.max(max_abs(cost.iter()));
                dyn_scale = dyn_scale.max(max_abs(rd.iter()));
            }
            add_assign(rd, cost);
            if k < horizon {
                let cost = &mut self.cost_u[k * lm..(k + 1) * lm];
                cost.copy_from_slice(&self.hu[k * lm..(k + 1) * lm]);
                mat_vec_add(&self.hr, lm, &self.u[k * lm..(k + 1) * lm], m, cost);
                let rd = &mut self.rd_u[k * lm..(k + 1) * lm];
                rd.fill(0.0);
                mat_tvec_add(&self.b[k * n * lm..(k + 1) * n * lm], lm, &self.pi[k * ln..(k + 1) * ln], n, rd);
                cost_scale = cost_scale.max(max_abs(cost.iter()));
                dyn_scale = dyn_scale.max(max_abs(rd.iter()));
                add_assign(rd, cost);
            }
        }
        let (mut complementarity, mut bound_scale, mut rhs_scale) = (0.0, 0.0f64, 1.0f64);
        for r in 0..self.bounds.len() {
            let Bound { var, sign, .. } = self.bounds[r];
            match self.slot(var) {
                (true, idx) => self.rd_u[idx] += sign * self.lam[r],
                (false, idx) => self.rd_x[idx] += sign * self.lam[r],
            }
            bound_scale = bound_scale.max(self.lam[r].abs());
            rhs_scale = rhs_scale.max(self.rhs[r].abs());
            self.r_p[r] = sign * self.value(var) + self.s[r] - self.rhs[r];
            complementarity += self.s[r] * self.lam[r];
        }
        let mut state_scale = 1.0f64;
        for k in 0..horizon {
            let next = &self.x[(k + 1) * ln..(k + 2) * ln];
            let r = &mut self.r_dyn[k * ln..(k + 1) * ln];
            for ((o, &d), &xn) in r.iter_mut().zip(&self.d[k * ln..(k + 1) * ln]).zip(next) {
                *o = d - xn;
                state_scale = state_scale.max(xn.abs()).max(d.abs());
            }
            mat_vec_add(&self.a[k * n * ln..(k + 1) * n * ln], ln, &self.x[k * ln..(k + 1) * ln], n, r);
            mat_vec_add(&self.b[k * n * lm..(k + 1) * n * lm], lm, &self.u[k * lm..(k + 1) * lm], n, r);
        }
        // x_0 is fixed: its stationarity row has no meaning.
        let stat = max_abs(self.rd_x[ln..].iter().chain(&self.rd_u)) / cost_scale.max(dyn_scale).max(bound_scale);
        let dyn_res = max_abs(self.r_dyn.iter()) / state_scale;
        let prim = max_abs(self.r_p.iter()) / rhs_scale;
        let mu = if self.bounds.is_empty() { 0.0 } else { complementarity / self.bounds.len() as f64 };
        (stat, dyn_res, prim, mu)
    }

    /// The barrier terms `lambda_j / s_j`, summed per variable.
    #[inline(always)]
    fn barrier_diagonal(&mut self) {
        self.sig_x.fill(0.0);
        self.sig_u.fill(0.0);
        for r in 0..self.bounds.len() {
            let sigma = self.lam[r] / self.s[r];
            match self.slot(self.bounds[r].var) {
                (true, idx) => self.sig_u[idx] += sigma,
                (false, idx) => self.sig_x[idx] += sigma,
            }
        }
    }

    /// The matrix part of the backward Riccati recursion; false if some `Hu_k` is not positive
    /// definite. Every product is a sequence of whole-row additions over padded rows.
    #[inline(always)]
    fn factorize(&mut self) -> bool {
        let (n, m, ln, lm, horizon) = (self.n, self.m, self.ln, self.lm, self.horizon);
        let pn = n * ln;
        {
            let p_n = &mut self.p_mat[horizon * pn..(horizon + 1) * pn];
            p_n.copy_from_slice(&self.hqn);
            for i in 0..n {
                p_n[i * ln + i] += self.sig_x[horizon * ln + i];
            }
        }
        for k in (0..horizon).rev() {
            let (head, tail) = self.p_mat.split_at_mut((k + 1) * pn);
            let p_next = &tail[..pn];
            let p_k = &mut head[k * pn..(k + 1) * pn];
            let (a, b) = (&self.a[k * n * ln..(k + 1) * n * ln], &self.b[k * n * lm..(k + 1) * n * lm]);
            // PA = P A, PB = P B (P is symmetric: its rows are its columns).
            mat_mul(p_next, ln, a, ln, n, n, &mut self.pa);
            mat_mul(p_next, ln, b, lm, n, n, &mut self.pb);
            // Hu = H_R + Sigma_u + B^T P B, G = B^T P A.
            self.bpb.copy_from_slice(&self.hr);
            mat_tmul_add(b, lm, &self.pb, lm, n, m, &mut self.bpb);
            let chol = &mut self.chol[k * m * m..(k + 1) * m * m];
            for i in 0..m {
                for j in 0..m {
                    chol[i * m + j] = self.bpb[i * lm + j];
                }
                chol[i * m + i] += self.sig_u[k * lm + i];
            }
            let g = &mut self.g_mat[k * m * ln..(k + 1) * m * ln];
            g.fill(0.0);
            mat_tmul_add(b, lm, &self.pa, ln, n, m, g);
            if !cholesky(chol, m) {
                return false;
            }
            // K = -Hu^-1 G: both triangular solves on whole rows of G.
            let gain = &mut self.gain[k * m * ln..(k + 1) * m * ln];
            for (o, &v) in gain.iter_mut().zip(g.iter()) {
                *o = -v;
            }
            cholesky_solve_rows(chol, m, ln, gain);
            // P_k = H_Q + Sigma_x + A^T P A + G^T K, symmetrized.
            p_k.copy_from_slice(&self.hq);
            for i in 0..n {
                p_k[i * ln + i] += self.sig_x[k * ln + i];
            }
            mat_tmul_add(a, ln, &self.pa, ln, n, n, p_k);
            mat_tmul_add(g, ln, gain, ln, m, n, p_k);
            for i in 0..n {
                for j in 0..i {
                    let v = 0.5 * (p_k[i * ln + j] + p_k[j * ln + i]);
                    p_k[i * ln + j] = v;
                    p_k[j * ln + i] = v;
                }
            }
        }
        true
    }

    /// The Newton direction for the current `r_c` (residuals and factors must be current):
    /// linear terms, the vector part of the recursion, the forward pass, then `ds`, `dlambda`.
    #[inline(always)]
    fn newton_direction(&mut self) {
        let (n, m, ln, lm, horizon) = (self.n, self.m, self.ln, self.lm, self.horizon);
        let pn = n * ln;
        // g = H w + h + C^T lambda + C^T S^-1 (Lambda r_p - r_c).
        self.g_x.copy_from_slice(&self.cost_x);
        self.g_u.copy_from_slice(&self.cost_u);
        for r in 0..self.bounds.len() {
            let Bound { var, sign, .. } = self.bounds[r];
            let term = sign * (self.lam[r] + (self.lam[r] * self.r_p[r] - self.r_c[r]) / self.s[r]);
            match self.slot(var) {
                (true, idx) => self.g_u[idx] += term,
                (false, idx) => self.g_x[idx] += term,
            }
        }
        // Backward: v = P r_dyn + p, k = -Hu^-1 (g_u + B^T v), p = g_x + A^T v + G^T k.
        self.p_vec[horizon * ln..].copy_from_slice(&self.g_x[horizon * ln..]);
        for k in (0..horizon).rev() {
            let p_next = &self.p_mat[(k + 1) * pn..(k + 2) * pn];
            let (a, b) = (&self.a[k * n * ln..(k + 1) * n * ln], &self.b[k * n * lm..(k + 1) * n * lm]);
            self.tmp_n.copy_from_slice(&self.p_vec[(k + 1) * ln..(k + 2) * ln]);
            mat_vec_add(p_next, ln, &self.r_dyn[k * ln..(k + 1) * ln], n, &mut self.tmp_n);
            self.tmp_m.copy_from_slice(&self.g_u[k * lm..(k + 1) * lm]);
            mat_tvec_add(b, lm, &self.tmp_n, n, &mut self.tmp_m);
            for v in self.tmp_m.iter_mut() {
                *v = -*v;
            }
            cholesky_solve(&self.chol[k * m * m..(k + 1) * m * m], m, &mut self.tmp_m);
            self.k_ff[k * lm..(k + 1) * lm].copy_from_slice(&self.tmp_m);
            let g = &self.g_mat[k * m * ln..(k + 1) * m * ln];
            let p_k = &mut self.p_vec[k * ln..(k + 1) * ln];
            p_k.copy_from_slice(&self.g_x[k * ln..(k + 1) * ln]);
            mat_tvec_add(a, ln, &self.tmp_n, n, p_k);
            mat_tvec_add(g, ln, &self.tmp_m, m, p_k);
        }
        // Forward: du = K dx + k, dx+ = A dx + B du + r_dyn, pi+ = P dx+ + p.
        self.dx[..ln].fill(0.0);
        for k in 0..horizon {
            let (a, b) = (&self.a[k * n * ln..(k + 1) * n * ln], &self.b[k * n * lm..(k + 1) * n * lm]);
            let gain = &self.gain[k * m * ln..(k + 1) * m * ln];
            let (dx_head, dx_tail) = self.dx.split_at_mut((k + 1) * ln);
            let dx_k = &dx_head[k * ln..];
            let du_k = &mut self.du[k * lm..(k + 1) * lm];
            du_k.copy_from_slice(&self.k_ff[k * lm..(k + 1) * lm]);
            mat_vec_add(gain, ln, dx_k, m, du_k);
            let dx_next = &mut dx_tail[..ln];
            dx_next.copy_from_slice(&self.r_dyn[k * ln..(k + 1) * ln]);
            mat_vec_add(a, ln, dx_k, n, dx_next);
            mat_vec_add(b, lm, du_k, n, dx_next);
            let p_next = &self.p_mat[(k + 1) * pn..(k + 2) * pn];
            let dpi = &mut self.dpi[k * ln..(k + 1) * ln];
            dpi.copy_from_slice(&self.p_vec[(k + 1) * ln..(k + 2) * ln]);
            mat_vec_add(p_next, ln, dx_next, n, dpi);
            for (d, &pi) in dpi.iter_mut().zip(&self.pi[k * ln..(k + 1) * ln]) {
                *d -= pi;
            }
        }
        for r in 0..self.bounds.len() {
            let Bound { var, sign, .. } = self.bounds[r];
            self.ds[r] = -self.r_p[r] - sign * self.step_value(var);
            self.dlam[r] = (-self.r_c[r] - self.lam[r] * self.ds[r]) / self.s[r];
        }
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

/// `c += v * b` over whole blocks (lengths are multiples of [`LANES`]).
#[inline(always)]
fn axpy(c: &mut [f64], v: f64, b: &[f64]) {
    // Whole blocks are loaded before any is stored, which tells the compiler the rows do not
    // overlap; element by element it must assume they might, and stays scalar.
    for (cb, bb) in c.as_chunks_mut::<LANES>().0.iter_mut().zip(b.as_chunks::<LANES>().0) {
        let (mut cv, bv) = (*cb, *bb);
        for l in 0..LANES {
            cv[l] += v * bv[l];
        }
        *cb = cv;
    }
}

/// `c += b` over whole blocks.
#[inline(always)]
fn add_assign(c: &mut [f64], b: &[f64]) {
    for (cb, bb) in c.as_chunks_mut::<LANES>().0.iter_mut().zip(b.as_chunks::<LANES>().0) {
        let (mut cv, bv) = (*cb, *bb);
        for l in 0..LANES {
            cv[l] += bv[l];
        }
        *cb = cv;
    }
}

/// The dot product of two padded rows: one accumulator per lane, then a fixed pairwise sum.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; LANES];
    for (ab, bb) in a.as_chunks::<LANES>().0.iter().zip(b.as_chunks::<LANES>().0) {
        let (av, bv) = (*ab, *bb);
        for l in 0..LANES {
            acc[l] += av[l] * bv[l];
        }
    }
    ((acc[0] + acc[4]) + (acc[2] + acc[6])) + ((acc[1] + acc[5]) + (acc[3] + acc[7]))
}

/// `c (rows x ldc) = a (rows x inner, row stride lda) b (inner rows of stride ldc)`.
#[inline(always)]
fn mat_mul(a: &[f64], lda: usize, b: &[f64], ldc: usize, rows: usize, inner: usize, c: &mut [f64]) {
    for i in 0..rows {
        let c_row = &mut c[i * ldc..(i + 1) * ldc];
        c_row.fill(0.0);
        for l in 0..inner {
            axpy(c_row, a[i * lda + l], &b[l * ldc..(l + 1) * ldc]);
        }
    }
}

/// `c (rows x ldc) += a^T b` with `a` (inner x rows, stride lda) and `b` (inner x ldc).
#[inline(always)]
fn mat_tmul_add(a: &[f64], lda: usize, b: &[f64], ldc: usize, inner: usize, rows: usize, c: &mut [f64]) {
    for l in 0..inner {
        let b_row = &b[l * ldc..(l + 1) * ldc];
        for i in 0..rows {
            axpy(&mut c[i * ldc..(i + 1) * ldc], a[l * lda + i], b_row);
        }
    }
}

/// `y[..rows] += a x` with `a` (rows x lda) and `x` padded to `lda`.
#[inline(always)]
fn mat_vec_add(a: &[f64], lda: usize, x: &[f64], rows: usize, y: &mut [f64]) {
    for i in 0..rows {
        y[i] += dot(&a[i * lda..(i + 1) * lda], &x[..lda]);
    }
}

/// `y (padded to lda) += a^T x[..rows]` with `a` (rows x lda).
#[inline(always)]
fn mat_tvec_add(a: &[f64], lda: usize, x: &[f64], rows: usize, y: &mut [f64]) {
    for i in 0..rows {
        axpy(&mut y[..lda], x[i], &a[i * lda..(i + 1) * lda]);
    }
}

/// Solves `L L^T Y = Y0` in place for the `m x q` row-major right-hand side `Y0` (`q` padded).
#[inline(always)]
fn cholesky_solve_rows(l: &[f64], m: usize, q: usize, rows: &mut [f64]) {
    for i in 0..m {
        let (done, rest) = rows.split_at_mut(i * q);
        let row = &mut rest[..q];
        for j in 0..i {
            axpy(row, -l[i * m + j], &done[j * q..(j + 1) * q]);
        }
        let inv = 1.0 / l[i * m + i];
        row.iter_mut().for_each(|v| *v *= inv);
    }
    for i in (0..m).rev() {
        let (head, later) = rows.split_at_mut((i + 1) * q);
        let row = &mut head[i * q..];
        for j in i + 1..m {
            axpy(row, -l[j * m + i], &later[(j - i - 1) * q..(j - i) * q]);
        }
        let inv = 1.0 / l[i * m + i];
        row.iter_mut().for_each(|v| *v *= inv);
    }
}

/// The largest absolute value, NaN if any value is NaN (a plain `max` would skip it).
#[inline(always)]
fn max_abs<'a>(values: impl Iterator<Item = &'a f64>) -> f64 {
    values.fold(0.0, |acc, v| if v.abs() <= acc { acc } else { v.abs() })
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
    ipm: Ipm,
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
        Ok(Self {
            ipm: Ipm::new(ocp),
            settings,
            fallback: SparseQp::new(ocp, 0, settings)?,
            fallback_ready: false,
            used_fallback: false,
            fallbacks: 0,
        })
    }

    /// Whether the structured path can pose `ocp` with `path_dim` user constraints.
    pub(crate) fn supports(ocp: &Ocp, path_dim: usize) -> bool {
        ocp.soft_box.is_none() && path_dim == 0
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
        self.ipm.load(ocp, lin);
        check_finite("QP linear cost", &self.ipm.hx)?;
        check_finite("QP linear cost", &self.ipm.hu)?;
        check_finite("QP bounds", &self.ipm.rhs)?;
        if !self.fallback_ready {
            self.fallback.build(ocp, lin)?;
            self.fallback_ready = true;
        }
        Ok(())
    }

    fn solve(&mut self, ocp: &Ocp, lin: &Linearization<'_>, dx0: &[f64]) -> QpOutcome {
        self.used_fallback = false;
        match self.ipm.solve(dx0, &self.settings) {
            Ok(iterations) => QpOutcome { failure: None, inaccurate: false, iterations },
            Err((_, riccati_iterations)) => {
                self.used_fallback = true;
                self.fallbacks += 1;
                let outcome = match self.fallback.build(ocp, lin) {
                    Ok(()) => self.fallback.solve(ocp, lin, dx0),
                    Err(_) => QpOutcome { failure: Some(QpFailure::Numerical), inaccurate: false, iterations: 0 },
                };
                QpOutcome { iterations: riccati_iterations + outcome.iterations, ..outcome }
            }
        }
    }

    fn step(&self, lin: &Linearization<'_>, dx0: &[f64], dx: &mut [f64], du: &mut [f64], slacks: &mut [f64]) {
        if self.used_fallback {
            return self.fallback.step(lin, dx0, dx, du, slacks);
        }
        let (n, m, ln, lm) = (self.ipm.n, self.ipm.m, self.ipm.ln, self.ipm.lm);
        for (k, row) in dx.chunks_exact_mut(n).enumerate() {
            row.copy_from_slice(&self.ipm.x[k * ln..k * ln + n]);
        }
        for (k, row) in du.chunks_exact_mut(m).enumerate() {
            row.copy_from_slice(&self.ipm.u[k * lm..k * lm + m]);
        }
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
        for (bound, &dual) in self.ipm.bounds.iter().zip(&self.ipm.lam) {
            f(bound.row, dual);
        }
    }

    fn structured_fallbacks(&self) -> u64 {
        self.fallbacks
    }
}
