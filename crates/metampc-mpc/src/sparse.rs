//! The sparse (non-condensed) QP of one Gauss-Newton SQP iteration.
//!
//! The steps of every stage stay variables, ordered stage by stage,
//! `z = [dx_0, du_0, dx_1, du_1, ..., dx_{N-1}, du_{N-1}, dx_N, slacks]`, and the linearized
//! dynamics are equality rows: `dx_0 = x(t) - xb_0` and `A_k dx_k + B_k du_k - dx_{k+1} = -d_k`.
//! The cost Hessian is block diagonal, `P = 2 blkdiag(Q, R, ..., Q, R, Q_N)` (`2 w2` on the
//! slacks), with `q = 2 [Q (xb_k - xr_k); R (ub_k - ur_k); ...]`. Inequalities are single-stage
//! rows (input and state boxes, soft boxes with their slack, linearized path constraints), so
//! the KKT matrix is banded and its factorization costs `O(N (n + m)^3)` instead of the
//! `O((N m)^3)` of the dense condensed Hessian.
//!
//! Only the first `n` entries of `b` depend on the measured state, so `feedback()` changes
//! nothing else. The multipliers of the equality rows are the NLP's dynamics multipliers.

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use metampc_core::Deadline;

use crate::error::{Result, check_finite};
use crate::ocp::Ocp;
use crate::qp::{BoundRow, ClarabelQp, Linearization, QpBackend, QpForm, QpOutcome, QpSettings};

/// Where a constraint-matrix entry's value comes from.
#[derive(Clone, Copy, Debug)]
enum ASource {
    One,
    MinusOne,
    A { k: usize, p: usize, i: usize },
    B { k: usize, p: usize, j: usize },
    Gx { k: usize, r: usize, i: usize },
    Gu { k: usize, r: usize, j: usize },
}

/// Where a cost-Hessian entry's value comes from.
#[derive(Clone, Copy, Debug)]
enum PSource {
    Q { i: usize, j: usize },
    R { i: usize, j: usize },
    Terminal { i: usize, j: usize },
    Slack,
}

/// What sets the right-hand side of an inequality row.
#[derive(Clone, Copy, Debug)]
enum Rhs {
    Bound(BoundRow),
    SoftUpper { k: usize, i: usize },
    SoftLower { k: usize, i: usize },
    Zero,
    Path { k: usize, r: usize },
}

pub(crate) struct SparseQp {
    n: usize,
    m: usize,
    horizon: usize,
    nc: usize,
    num_slacks: usize,
    soft_components: Vec<usize>,
    equalities: usize,
    rhs: Vec<Rhs>,
    p_src: Vec<PSource>,
    a_src: Vec<ASource>,
    slack_linear: f64,
    slack_quadratic: f64,
    /// The QP over every stage's steps and the slacks.
    qp: ClarabelQp,
}

impl SparseQp {
    fn xcol(&self, k: usize, i: usize) -> usize {
        k * (self.n + self.m) + i
    }
    fn ucol(&self, k: usize, j: usize) -> usize {
        k * (self.n + self.m) + self.n + j
    }
    fn scol(&self, s: usize) -> usize {
        self.horizon * (self.n + self.m) + self.n + s
    }

    pub(crate) fn new(ocp: &Ocp, path_dim: usize, settings: QpSettings) -> Result<Self> {
        settings.validate()?;
        let (n, m, horizon) = (ocp.n, ocp.m, ocp.horizon);
        let soft_components: Vec<usize> = match &ocp.soft_box {
            Some(s) => (0..n).filter(|&i| s.bounds.lower[i].is_finite() || s.bounds.upper[i].is_finite()).collect(),
            None => Vec::new(),
        };
        let num_slacks = horizon * soft_components.len();
        let nvars = horizon * (n + m) + n + num_slacks;
        let (slack_linear, slack_quadratic) =
            ocp.soft_box.as_ref().map_or((0.0, 0.0), |s| (s.penalty.linear, s.penalty.quadratic));
        let mut sparse = Self {
            n,
            m,
            horizon,
            nc: path_dim,
            num_slacks,
            soft_components: soft_components.clone(),
            equalities: (horizon + 1) * n,
            rhs: Vec::new(),
            p_src: Vec::new(),
            a_src: Vec::new(),
            slack_linear,
            slack_quadratic,
            qp: ClarabelQp::new(empty(), empty(), Vec::new(), settings),
        };
        // Constraint entries as (row, column, source).
        let mut entries: Vec<(usize, usize, ASource)> = Vec::new();
        for i in 0..n {
            entries.push((i, sparse.xcol(0, i), ASource::One));
        }
        for k in 0..horizon {
            for p in 0..n {
                let row = n + k * n + p;
                for i in 0..n {
                    entries.push((row, sparse.xcol(k, i), ASource::A { k, p, i }));
                }
                for j in 0..m {
                    entries.push((row, sparse.ucol(k, j), ASource::B { k, p, j }));
                }
                entries.push((row, sparse.xcol(k + 1, p), ASource::MinusOne));
            }
        }
        let mut row = sparse.equalities;
        let mut rhs = Vec::new();
        let mut push = |entries: &mut Vec<(usize, usize, ASource)>, cols: &[(usize, ASource)], r: Rhs| {
            for &(c, s) in cols {
                entries.push((row, c, s));
            }
            rhs.push(r);
            row += 1;
        };
        for bound in BoundRow::all(ocp) {
            let entry = match bound {
                BoundRow::InputUpper { k, j } => (sparse.ucol(k, j), ASource::One),
                BoundRow::InputLower { k, j } => (sparse.ucol(k, j), ASource::MinusOne),
                BoundRow::StateUpper { k, i } => (sparse.xcol(k, i), ASource::One),
                BoundRow::StateLower { k, i } => (sparse.xcol(k, i), ASource::MinusOne),
            };
            push(&mut entries, &[entry], Rhs::Bound(bound));
        }
        if let Some(sb) = &ocp.soft_box {
            for k in 1..=horizon {
                for (c, &i) in soft_components.iter().enumerate() {
                    let s = sparse.scol((k - 1) * soft_components.len() + c);
                    if sb.bounds.upper[i].is_finite() {
                        push(
                            &mut entries,
                            &[(sparse.xcol(k, i), ASource::One), (s, ASource::MinusOne)],
                            Rhs::SoftUpper { k, i },
                        );
                    }
                    if sb.bounds.lower[i].is_finite() {
                        push(
                            &mut entries,
                            &[(sparse.xcol(k, i), ASource::MinusOne), (s, ASource::MinusOne)],
                            Rhs::SoftLower { k, i },
                        );
                    }
                }
            }
            for s in 0..num_slacks {
                push(&mut entries, &[(sparse.scol(s), ASource::MinusOne)], Rhs::Zero);
            }
        }
        for k in 0..horizon {
            for r in 0..path_dim {
                let mut cols: Vec<(usize, ASource)> =
                    (0..n).map(|i| (sparse.xcol(k, i), ASource::Gx { k, r, i })).collect();
                cols.extend((0..m).map(|j| (sparse.ucol(k, j), ASource::Gu { k, r, j })));
                push(&mut entries, &cols, Rhs::Path { k, r });
            }
        }
        let rows = row;
        entries.sort_by_key(|&(r, c, _)| (c, r));
        let (a_csc, a_src) = csc(rows, nvars, &entries);
        // Cost Hessian: the upper triangles of every stage block, then the slack diagonal. The
        // weights are fixed, so only their nonzeros (and the diagonal) are stored: Clarabel
        // evaluates x^T P x several times per iteration.
        let mut p_entries: Vec<(usize, usize, PSource)> = Vec::new();
        let stored = |w: &[f64], d: usize, i: usize, j: usize| i == j || w[i * d + j] != 0.0;
        for k in 0..=horizon {
            let w = if k == horizon { &ocp.q_terminal } else { &ocp.q };
            for j in 0..n {
                for i in (0..=j).filter(|&i| stored(w, n, i, j)) {
                    let src = if k == horizon { PSource::Terminal { i, j } } else { PSource::Q { i, j } };
                    p_entries.push((sparse.xcol(k, i), sparse.xcol(k, j), src));
                }
            }
            if k < horizon {
                for j in 0..m {
                    for i in (0..=j).filter(|&i| stored(&ocp.r, m, i, j)) {
                        p_entries.push((sparse.ucol(k, i), sparse.ucol(k, j), PSource::R { i, j }));
                    }
                }
            }
        }
        for s in 0..num_slacks {
            p_entries.push((sparse.scol(s), sparse.scol(s), PSource::Slack));
        }
        p_entries.sort_by_key(|&(r, c, _)| (c, r));
        let (p_csc, p_src) = csc(nvars, nvars, &p_entries);
        let cones = vec![
            SupportedConeT::ZeroConeT(sparse.equalities),
            SupportedConeT::NonnegativeConeT(rows - sparse.equalities),
        ];
        sparse.rhs = rhs;
        sparse.p_src = p_src;
        sparse.a_src = a_src;
        sparse.qp = ClarabelQp::new(p_csc, a_csc, cones, settings);
        Ok(sparse)
    }
}

impl QpBackend for SparseQp {
    fn form(&self) -> QpForm {
        QpForm::Sparse
    }

    /// Fills `P`, `q`, `A` and every entry of `b` except the initial-state rows.
    fn build(&mut self, ocp: &Ocp, lin: &Linearization<'_>) -> Result<()> {
        let (n, m, nc) = (self.n, self.m, self.nc);
        for (dst, src) in self.qp.p.nzval.iter_mut().zip(&self.p_src) {
            *dst = match *src {
                PSource::Q { i, j } => 2.0 * ocp.q[i * n + j],
                PSource::R { i, j } => 2.0 * ocp.r[i * m + j],
                PSource::Terminal { i, j } => 2.0 * ocp.q_terminal[i * n + j],
                PSource::Slack => 2.0 * self.slack_quadratic,
            };
        }
        for (dst, src) in self.qp.a.nzval.iter_mut().zip(&self.a_src) {
            *dst = match *src {
                ASource::One => 1.0,
                ASource::MinusOne => -1.0,
                ASource::A { k, p, i } => lin.a[k * n * n + p * n + i],
                ASource::B { k, p, j } => lin.b[k * n * m + p * m + j],
                ASource::Gx { k, r, i } => lin.gx[(k * nc + r) * n + i],
                ASource::Gu { k, r, j } => lin.gu[(k * nc + r) * m + j],
            };
        }
        for k in 0..=self.horizon {
            let w = if k == self.horizon { &ocp.q_terminal } else { &ocp.q };
            for i in 0..n {
                let g: f64 = (0..n).map(|j| w[i * n + j] * (lin.xb[k * n + j] - lin.x_ref[k * n + j])).sum();
                let col = self.xcol(k, i);
                self.qp.q[col] = 2.0 * g;
            }
            if k < self.horizon {
                for i in 0..m {
                    let g: f64 = (0..m).map(|j| ocp.r[i * m + j] * (lin.ub[k * m + j] - lin.u_ref[k * m + j])).sum();
                    let col = self.ucol(k, i);
                    self.qp.q[col] = 2.0 * g;
                }
            }
        }
        let first_slack = self.scol(0);
        for v in &mut self.qp.q[first_slack..] {
            *v = self.slack_linear;
        }
        for k in 0..self.horizon {
            for i in 0..n {
                self.qp.b[n + k * n + i] = -lin.defects[k * n + i];
            }
        }
        let soft = ocp.soft_box.as_ref().map(|s| &s.bounds);
        for (r, rhs) in self.rhs.iter().enumerate() {
            let xb = |k: usize, i: usize| lin.xb[k * n + i];
            self.qp.b[self.equalities + r] = match *rhs {
                Rhs::Bound(row) => row.rhs(ocp, lin),
                Rhs::SoftUpper { k, i } => soft.map_or(0.0, |b| b.upper[i]) - xb(k, i),
                Rhs::SoftLower { k, i } => xb(k, i) - soft.map_or(0.0, |b| b.lower[i]),
                Rhs::Zero => 0.0,
                Rhs::Path { k, r } => -lin.g[k * nc + r],
            };
        }
        // Indices into the stored nonzeros of P and A, into q, and into b past the n rows that
        // feedback() fills with the measured state.
        check_finite("sparse QP Hessian", &self.qp.p.nzval)?;
        check_finite("sparse QP constraint matrix", &self.qp.a.nzval)?;
        check_finite("sparse QP linear cost", &self.qp.q)?;
        check_finite("sparse QP constraint bounds", &self.qp.b[n..])?;
        if !self.qp.is_built() {
            self.qp.b[..n].fill(0.0);
        }
        self.qp.load(true)
    }

    fn solve(&mut self, _ocp: &Ocp, _lin: &Linearization<'_>, dx0: &[f64], deadline: Deadline) -> QpOutcome {
        let n = self.n;
        self.qp.b[..n].copy_from_slice(dx0);
        self.qp.solve(false, deadline)
    }

    /// The step: states `(N + 1) x n`, inputs `N x m`, slacks.
    fn step(&self, _lin: &Linearization<'_>, _dx0: &[f64], dx: &mut [f64], du: &mut [f64], slacks: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        for k in 0..=self.horizon {
            let c = self.xcol(k, 0);
            dx[k * n..(k + 1) * n].copy_from_slice(&self.qp.z[c..c + n]);
            if k < self.horizon {
                let c = self.ucol(k, 0);
                du[k * m..(k + 1) * m].copy_from_slice(&self.qp.z[c..c + m]);
            }
        }
        let s0 = self.scol(0);
        slacks.copy_from_slice(&self.qp.z[s0..]);
    }

    fn settings(&self) -> QpSettings {
        self.qp.settings()
    }

    fn set_settings(&mut self, settings: QpSettings) -> Result<()> {
        self.qp.set_settings(settings)
    }

    fn num_slacks(&self) -> usize {
        self.num_slacks
    }

    fn soft_components(&self) -> &[usize] {
        &self.soft_components
    }

    fn bound_duals(&self, f: &mut dyn FnMut(BoundRow, f64)) {
        for (row, &dual) in self.rhs.iter().zip(&self.qp.duals[self.equalities..]) {
            if let Rhs::Bound(bound) = *row {
                f(bound, dual);
            }
        }
    }
}

/// A 0 x 0 matrix, the placeholder until the patterns are known.
fn empty() -> CscMatrix<f64> {
    CscMatrix::new(0, 0, vec![0], vec![], vec![])
}

/// A CSC matrix from entries sorted by (column, row), and the source of each stored value.
fn csc<S: Copy>(rows: usize, cols: usize, entries: &[(usize, usize, S)]) -> (CscMatrix<f64>, Vec<S>) {
    let mut colptr = vec![0; cols + 1];
    for &(_, c, _) in entries {
        colptr[c + 1] += 1;
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    let rowval = entries.iter().map(|&(r, _, _)| r).collect();
    let src = entries.iter().map(|&(_, _, s)| s).collect();
    (CscMatrix::new(rows, cols, colptr, rowval, vec![0.0; entries.len()]), src)
}
