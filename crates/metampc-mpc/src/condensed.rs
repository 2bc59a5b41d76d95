//! The condensed QP of one Gauss-Newton SQP iteration, solved by Clarabel.
//!
//! Linearizing the multiple-shooting problem at a guess `(xb, ub)` gives, for the steps
//! `dx_k = x_k - xb_k` and `du_k = u_k - ub_k`,
//! `dx_{k+1} = A_k dx_k + B_k du_k + d_k` with the defects `d_k = phi(xb_k, ub_k) - xb_{k+1}` and
//! `dx_0 = x(t) - xb_0`. Eliminating the states (condensing) writes every state as an affine
//! function of the inputs and of `dx_0`:
//!
//! `dx_k = E_k dx_0 + G_k du + c_k`, with `E_0 = I`, `G_0 = 0`, `c_0 = 0`,
//! `E_{k+1} = A_k E_k`, `G_{k+1} = A_k G_k + B_k S_k`, `c_{k+1} = A_k c_k + d_k`
//! (`S_k` selects `du_k`). The cost becomes `du^T H du + 2 (h0 + F dx_0)^T du + const`, with
//! `H = blkdiag(R) + sum_{k>=1} G_k^T Q_k G_k`, `h0 = blkdiag(R)(ub - ur) + sum G_k^T Q_k (xb_k - xr_k + c_k)`
//! and `F = sum G_k^T Q_k E_k`. Every inequality is a row `a^T z <= b0 + C dx_0` over
//! `z = [du; slacks]`. All of it (`H`, `h0`, `F`, the rows, `b0`, `C`) is computed in
//! `prepare()`, before the state is measured; `feedback()` then only forms `q = 2 (h0 + F dx_0)`
//! and `b = b0 + C dx_0` and solves.
//!
//! Clarabel minimizes `1/2 z^T P z + q^T z` s.t. `A z + s = b`, `s >= 0`, so `P = 2 H` (and
//! `2 w2` on the slacks): its objective is the NLP cost up to a constant and its duals are the
//! NLP's multipliers. The sparsity pattern (dense `H`, the block-triangular constraint rows) is

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use metampc_core::{Deadline, matmul};

use crate::error::{Result, check_finite};
use crate::ocp::Ocp;
use crate::qp::{BoundRow, ClarabelQp, Linearization, QpBackend, QpFailure, QpForm, QpOutcome, QpSettings};

/// One constraint row of the condensed QP.
#[derive(Clone, Copy, Debug)]
enum Row {
    Bound(BoundRow),
    SoftUpper { k: usize, i: usize, s: usize },
    SoftLower { k: usize, i: usize, s: usize },
    SlackNonneg { s: usize },
    Path { k: usize, r: usize },
}

/// The condensed QP with its buffers and the Clarabel solver.
pub(crate) struct CondensedQp {
    n: usize,
    m: usize,
    horizon: usize,
    nu: usize,
    nz: usize,
    nc: usize,
    rows: Vec<Row>,
    soft_components: Vec<usize>,
    e: Vec<f64>,
    g: Vec<f64>,
    c: Vec<f64>,
    w: Vec<f64>,
    h: Vec<f64>,
    h0: Vec<f64>,
    f: Vec<f64>,
    slack_linear: f64,
    slack_quadratic: f64,
    a_dense: Vec<f64>,
    b0: Vec<f64>,
    cmat: Vec<f64>,
    p_map: Vec<PEntry>,
    a_map: Vec<usize>,
    /// The QP over `z = [du; slacks]`.
    qp: ClarabelQp,
}

/// Where an entry of `P` comes from.
#[derive(Clone, Copy, Debug)]
enum PEntry {
    Hessian(usize),
    Slack,
}

impl CondensedQp {
    pub(crate) fn new(ocp: &Ocp, path_dim: usize, settings: QpSettings) -> Result<Self> {
        settings.validate()?;
        let (n, m, horizon) = (ocp.n, ocp.m, ocp.horizon);
        let nu = horizon * m;
        metampc_core::limits::elements("condensed QP (horizon x input_dim)^2", &[nu, nu])?;
        metampc_core::limits::elements("condensed QP sensitivities", &[horizon * n, nu + path_dim])?;
        let soft_components: Vec<usize> = match &ocp.soft_box {
            Some(s) => (0..n).filter(|&i| s.bounds.lower[i].is_finite() || s.bounds.upper[i].is_finite()).collect(),
            None => Vec::new(),
        };
        let ns = horizon * soft_components.len();
        let nz = nu + ns;
        let mut rows: Vec<Row> = BoundRow::all(ocp).map(Row::Bound).collect();
        if let Some(sb) = &ocp.soft_box {
            for k in 1..=horizon {
                for (c, &i) in soft_components.iter().enumerate() {
                    let s = (k - 1) * soft_components.len() + c;
                    if sb.bounds.upper[i].is_finite() {
                        rows.push(Row::SoftUpper { k, i, s });
                    }
                    if sb.bounds.lower[i].is_finite() {
                        rows.push(Row::SoftLower { k, i, s });
                    }
                }
            }
            for s in 0..ns {
                rows.push(Row::SlackNonneg { s });
            }
        }
        for k in 0..horizon {
            for r in 0..path_dim {
                rows.push(Row::Path { k, r });
            }
        }
        let nrows = rows.len();
        // Structural columns of each row: the inputs that can reach it, and its slack.
        let row_cols = |row: &Row| -> Vec<usize> {
            match *row {
                Row::Bound(BoundRow::InputUpper { k, j }) | Row::Bound(BoundRow::InputLower { k, j }) => {
                    vec![k * m + j]
                }
                Row::Bound(BoundRow::StateUpper { k, .. }) | Row::Bound(BoundRow::StateLower { k, .. }) => {
                    (0..k * m).collect()
                }
                Row::SoftUpper { k, s, .. } | Row::SoftLower { k, s, .. } => {
                    (0..k * m).chain(std::iter::once(nu + s)).collect()
                }
                Row::SlackNonneg { s } => vec![nu + s],
                Row::Path { k, .. } => (0..(k + 1) * m).collect(),
            }
        };
        let mut by_col: Vec<Vec<usize>> = vec![Vec::new(); nz];
        for (r, row) in rows.iter().enumerate() {
            for col in row_cols(row) {
                by_col[col].push(r);
            }
        }
        let (mut colptr, mut rowval, mut a_map) = (vec![0], Vec::new(), Vec::new());
        for (col, rs) in by_col.iter().enumerate() {
            for &r in rs {
                rowval.push(r);
                a_map.push(r * nz + col);
            }
            colptr.push(rowval.len());
        }
        let a_csc = CscMatrix::new(nrows, nz, colptr, rowval.clone(), vec![0.0; rowval.len()]);
        let (mut pcol, mut prow, mut p_map) = (vec![0], Vec::new(), Vec::new());
        for col in 0..nz {
            if col < nu {
                for r in 0..=col {
                    prow.push(r);
                    p_map.push(PEntry::Hessian(r * nu + col));
                }
            } else {
                prow.push(col);
                p_map.push(PEntry::Slack);
            }
            pcol.push(prow.len());
        }
        let p_csc = CscMatrix::new(nz, nz, pcol, prow.clone(), vec![0.0; prow.len()]);
        let (slack_linear, slack_quadratic) =
            ocp.soft_box.as_ref().map_or((0.0, 0.0), |s| (s.penalty.linear, s.penalty.quadratic));
        Ok(Self {
            n,
            m,
            horizon,
            nu,
            nz,
            nc: path_dim,
            rows,
            soft_components,
            e: vec![0.0; (horizon + 1) * n * n],
            g: vec![0.0; (horizon + 1) * n * nu],
            c: vec![0.0; (horizon + 1) * n],
            w: vec![0.0; n * nu],
            h: vec![0.0; nu * nu],
            h0: vec![0.0; nu],
            f: vec![0.0; nu * n],
            slack_linear,
            slack_quadratic,
            a_dense: vec![0.0; nrows * nz],
            b0: vec![0.0; nrows],
            cmat: vec![0.0; nrows * n],
            p_map,
            a_map,
            qp: ClarabelQp::new(p_csc, a_csc, vec![SupportedConeT::NonnegativeConeT(nrows)], settings),
        })
    }

    fn fill_rows(&mut self, ocp: &Ocp, lin: &Linearization<'_>) {
        let (n, m, nu, nz, nc) = (self.n, self.m, self.nu, self.nz, self.nc);
        self.a_dense.fill(0.0);
        self.cmat.fill(0.0);
        for (r, row) in self.rows.iter().enumerate() {
            let a_row = &mut self.a_dense[r * nz..(r + 1) * nz];
            let c_row = &mut self.cmat[r * n..(r + 1) * n];
            let g = &self.g;
            let e = &self.e;
            let c = &self.c;
            let state_row = |k: usize, i: usize| &g[k * n * nu + i * nu..k * n * nu + i * nu + k * m];
            let e_row = |k: usize, i: usize| &e[k * n * n + i * n..k * n * n + (i + 1) * n];
            let base = |k: usize, i: usize| lin.xb[k * n + i] + c[k * n + i];
            self.b0[r] = match *row {
                Row::Bound(BoundRow::InputUpper { k, j }) => {
                    a_row[k * m + j] = 1.0;
                    ocp.u_max[j] - lin.ub[k * m + j]
                }
                Row::Bound(BoundRow::InputLower { k, j }) => {
                    a_row[k * m + j] = -1.0;
                    lin.ub[k * m + j] - ocp.u_min[j]
                }
                Row::Bound(BoundRow::StateUpper { k, i }) | Row::SoftUpper { k, i, .. } => {
                    a_row[..k * m].copy_from_slice(state_row(k, i));
                    for (cv, &ev) in c_row.iter_mut().zip(e_row(k, i)) {
                        *cv = -ev;
                    }
                    if let Row::SoftUpper { s, .. } = *row {
                        a_row[nu + s] = -1.0;
                        ocp.soft_box.as_ref().map_or(0.0, |b| b.bounds.upper[i]) - base(k, i)
                    } else {
                        ocp.state_box.as_ref().map_or(0.0, |b| b.upper[i]) - base(k, i)
                    }
                }
                Row::Bound(BoundRow::StateLower { k, i }) | Row::SoftLower { k, i, .. } => {
                    for (a, &gv) in a_row[..k * m].iter_mut().zip(state_row(k, i)) {
                        *a = -gv;
                    }
                    c_row.copy_from_slice(e_row(k, i));
                    if let Row::SoftLower { s, .. } = *row {
                        a_row[nu + s] = -1.0;
                        base(k, i) - ocp.soft_box.as_ref().map_or(0.0, |b| b.bounds.lower[i])
                    } else {
                        base(k, i) - ocp.state_box.as_ref().map_or(0.0, |b| b.lower[i])
                    }
                }
                Row::SlackNonneg { s } => {
                    a_row[nu + s] = -1.0;
                    0.0
                }
                Row::Path { k, r: ri } => {
                    let gx = &lin.gx[(k * nc + ri) * n..(k * nc + ri + 1) * n];
                    let gu = &lin.gu[(k * nc + ri) * m..(k * nc + ri + 1) * m];
                    for (p, &gxp) in gx.iter().enumerate() {
                        if gxp != 0.0 {
                            for (a, &gv) in a_row[..k * m].iter_mut().zip(state_row(k, p)) {
                                *a += gxp * gv;
                            }
                            for (cv, &ev) in c_row.iter_mut().zip(e_row(k, p)) {
                                *cv -= gxp * ev;
                            }
                        }
                    }
                    for (a, &g) in a_row[k * m..(k + 1) * m].iter_mut().zip(gu) {
                        *a += g;
                    }
                    -lin.g[k * nc + ri] - gx.iter().enumerate().map(|(p, &v)| v * c[k * n + p]).sum::<f64>()
                }
            };
        }
    }

    /// `q = [2 (h0 + F dx0); w1]` and `b = b0 + C dx0`.
    fn form_vectors(&mut self, dx0: &[f64]) {
        let (n, nu) = (self.n, self.nu);
        for i in 0..nu {
            let f_row = &self.f[i * n..(i + 1) * n];
            self.qp.q[i] = 2.0 * (self.h0[i] + f_row.iter().zip(dx0).map(|(a, b)| a * b).sum::<f64>());
        }
        for v in &mut self.qp.q[nu..] {
            *v = self.slack_linear;
        }
        for (r, b) in self.qp.b.iter_mut().enumerate() {
            let c_row = &self.cmat[r * n..(r + 1) * n];
            *b = self.b0[r] + c_row.iter().zip(dx0).map(|(a, b)| a * b).sum::<f64>();
        }
    }
}

impl QpBackend for CondensedQp {
    fn form(&self) -> QpForm {
        QpForm::Condensed
    }

    /// Condenses the linearization and writes `P` and `A` into the solver (building it on the
    /// first call, so that its equilibration is computed from real data).
    fn build(&mut self, ocp: &Ocp, lin: &Linearization<'_>) -> Result<()> {
        let (n, m, nu, horizon) = (self.n, self.m, self.nu, self.horizon);
        // Forward recursion for E_k, G_k and c_k.
        self.e[..n * n].fill(0.0);
        for i in 0..n {
            self.e[i * n + i] = 1.0;
        }
        self.g[..n * nu].fill(0.0);
        self.c[..n].fill(0.0);
        for k in 0..horizon {
            let a = &lin.a[k * n * n..(k + 1) * n * n];
            let b = &lin.b[k * n * m..(k + 1) * n * m];
            let (done, rest) = self.e.split_at_mut((k + 1) * n * n);
            let (e_k, e_next) = (&done[k * n * n..], &mut rest[..n * n]);
            matmul(a, e_k, n, n, n, e_next);
            let (done, rest) = self.g.split_at_mut((k + 1) * n * nu);
            let (g_k, g_next) = (&done[k * n * nu..], &mut rest[..n * nu]);
            for i in 0..n {
                let row = &mut g_next[i * nu..(i + 1) * nu];
                row.fill(0.0);
                for p in 0..n {
                    let aip = a[i * n + p];
                    if aip != 0.0 {
                        for (o, &v) in row[..k * m].iter_mut().zip(&g_k[p * nu..p * nu + k * m]) {
                            *o += aip * v;
                        }
                    }
                }
                row[k * m..(k + 1) * m].copy_from_slice(&b[i * m..(i + 1) * m]);
            }
            let (done, rest) = self.c.split_at_mut((k + 1) * n);
            let (c_k, c_next) = (&done[k * n..], &mut rest[..n]);
            for i in 0..n {
                c_next[i] = lin.defects[k * n + i] + (0..n).map(|p| a[i * n + p] * c_k[p]).sum::<f64>();
            }
        }
        // Cost: H, h0, F.
        self.h.fill(0.0);
        self.h0.fill(0.0);
        self.f.fill(0.0);
        for k in 0..horizon {
            for i in 0..m {
                for j in 0..m {
                    self.h[(k * m + i) * nu + k * m + j] = ocp.r[i * m + j];
                }
                self.h0[k * m + i] =
                    (0..m).map(|j| ocp.r[i * m + j] * (lin.ub[k * m + j] - lin.u_ref[k * m + j])).sum();
            }
        }
        for k in 1..=horizon {
            let q = if k == horizon { &ocp.q_terminal } else { &ocp.q };
            let cols = k * m;
            let g_k = &self.g[k * n * nu..(k + 1) * n * nu];
            // W = Q G_k on the first k*m columns.
            for i in 0..n {
                let row = &mut self.w[i * nu..i * nu + cols];
                row.fill(0.0);
                for p in 0..n {
                    let qip = q[i * n + p];
                    if qip != 0.0 {
                        for (o, &v) in row.iter_mut().zip(&g_k[p * nu..p * nu + cols]) {
                            *o += qip * v;
                        }
                    }
                }
            }
            for p in 0..n {
                let g_row = &g_k[p * nu..p * nu + cols];
                let w_row = &self.w[p * nu..p * nu + cols];
                let offset = lin.xb[k * n + p] - lin.x_ref[k * n + p] + self.c[k * n + p];
                let e_row = &self.e[k * n * n + p * n..k * n * n + (p + 1) * n];
                for (i, &gi) in g_row.iter().enumerate() {
                    // Upper triangle of H only (Clarabel reads the upper part).
                    let h_row = &mut self.h[i * nu..i * nu + cols];
                    for (h, &wv) in h_row[i..].iter_mut().zip(&w_row[i..]) {
                        *h += gi * wv;
                    }
                    let wi = w_row[i];
                    self.h0[i] += wi * offset;
                    for (f, &ev) in self.f[i * n..(i + 1) * n].iter_mut().zip(e_row) {
                        *f += wi * ev;
                    }
                }
            }
        }
        self.fill_rows(ocp, lin);
        // Values into the fixed patterns.
        for (dst, entry) in self.qp.p.nzval.iter_mut().zip(&self.p_map) {
            *dst = match *entry {
                PEntry::Hessian(idx) => 2.0 * self.h[idx],
                PEntry::Slack => 2.0 * self.slack_quadratic,
            };
        }
        for (dst, &idx) in self.qp.a.nzval.iter_mut().zip(&self.a_map) {
            *dst = self.a_dense[idx];
        }
        // Indices into the stored nonzeros of P and A, and into b0.
        check_finite("condensed QP Hessian", &self.qp.p.nzval)?;
        check_finite("condensed QP constraint matrix", &self.qp.a.nzval)?;
        check_finite("condensed QP constraint bounds", &self.b0)?;
        if !self.qp.is_built() {
            let zeros = vec![0.0; n];
            self.form_vectors(&zeros);
        }
        self.qp.load(false)?;
        Ok(())
    }

    /// Solves for the initial-state step `dx0`; on success the step is in `self.qp.z`.
    fn solve(&mut self, _ocp: &Ocp, _lin: &Linearization<'_>, dx0: &[f64], deadline: Deadline) -> QpOutcome {
        self.form_vectors(dx0);
        if self.qp.is_built() && !self.qp.q.iter().chain(&self.qp.b).all(|v| v.is_finite()) {
            return QpOutcome::failed(QpFailure::NonFiniteStep, 0);
        }
        self.qp.solve(true, deadline)
    }

    /// The step from the last solution: inputs and slacks from `z`, states by the linearized
    /// dynamics from `dx0`.
    fn step(&self, lin: &Linearization<'_>, dx0: &[f64], dx: &mut [f64], du: &mut [f64], slacks: &mut [f64]) {
        let (a, b, defects) = (lin.a, lin.b, lin.defects);
        let (n, m, nu) = (self.n, self.m, self.nu);
        du.copy_from_slice(&self.qp.z[..nu]);
        slacks.copy_from_slice(&self.qp.z[nu..]);
        dx[..n].copy_from_slice(dx0);
        for k in 0..self.horizon {
            let (ak, bk) = (&a[k * n * n..(k + 1) * n * n], &b[k * n * m..(k + 1) * n * m]);
            for i in 0..n {
                let mut v = defects[k * n + i];
                for p in 0..n {
                    v += ak[i * n + p] * dx[k * n + p];
                }
                for j in 0..m {
                    v += bk[i * m + j] * du[k * m + j];
                }
                dx[(k + 1) * n + i] = v;
            }
        }
    }

    /// The current settings.
    fn settings(&self) -> QpSettings {
        self.qp.settings()
    }

    /// Replaces the QP settings (used by the offline SQP, which wants tighter tolerances).
    fn set_settings(&mut self, settings: QpSettings) -> Result<()> {
        self.qp.set_settings(settings)
    }

    /// Number of slack variables.
    fn num_slacks(&self) -> usize {
        self.nz - self.nu
    }

    /// Components of the state that have a soft bound.
    fn soft_components(&self) -> &[usize] {
        &self.soft_components
    }

    fn bound_duals(&self, f: &mut dyn FnMut(BoundRow, f64)) {
        for (row, &dual) in self.rows.iter().zip(&self.qp.duals) {
            if let Row::Bound(bound) = *row {
                f(bound, dual);
            }
        }
    }
}
