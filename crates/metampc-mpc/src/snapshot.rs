//! A copy of one real-time-iteration QP, to replay it outside the solver: regression fixtures
//! of QPs met in closed loop, and comparisons of the QP forms on the very same data.
//!
//! A snapshot holds the problem (weights, boxes), the linearization the QP was built from
//! (`A_k`, `B_k`, defects, the guess and the references) and the initial-state step `dx_0`,
//! i.e. everything [`RtiSolver::feedback`](crate::RtiSolver::feedback) hands the QP. Taking
//! one ([`RtiSolver::qp_snapshot`](crate::RtiSolver::qp_snapshot)) allocates, so it is for
//! diagnostics, off the control loop.
//!
//! **Text form.** One header line `metampc-qp-snapshots/1 <count> <checksum>` (FNV-1a 64 of
//! everything after the header line, in hex), then per snapshot one line per field, `name`
//! followed by its values; every number in Rust's shortest round-trip form, so a read snapshot
//! is bit-identical to the written one.

use metampc_core::files::fnv1a;

use crate::error::{MpcError, Result};
use crate::ocp::{Ocp, StateBox};
use crate::qp::{ClarabelSettings, Linearization, QpBackend, QpFailure, QpForm, QpSettings};
use crate::report::{SolverStatus, step_status};
use crate::riccati::RiccatiQp;
use crate::{condensed::CondensedQp, sparse::SparseQp};

/// One QP of the real-time iteration (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct QpSnapshot {
    /// The problem: dimensions, weights, boxes (no path constraints; a soft box is not stored
    /// in the text form).
    pub ocp: Ocp,
    /// The QP settings the solver used.
    pub settings: QpSettings,
    /// `A_k` (`N x n x n`, row-major per stage).
    pub a: Vec<f64>,
    /// `B_k` (`N x n x m`).
    pub b: Vec<f64>,
    /// Defects `phi(xb_k, ub_k) - xb_{k+1}` (`N x n`).
    pub defects: Vec<f64>,
    /// The guess the QP is posed around: states `(N + 1) x n`, inputs `N x m`.
    pub xb: Vec<f64>,
    /// Inputs of the guess.
    pub ub: Vec<f64>,
    /// State reference `(N + 1) x n`.
    pub x_ref: Vec<f64>,
    /// Input reference `N x m`.
    pub u_ref: Vec<f64>,
    /// The initial-state step `x(t) - xb_0`.
    pub dx0: Vec<f64>,
}

/// What one replayed solve gave.
#[derive(Clone, Debug, PartialEq)]
pub struct QpSolution {
    /// The status the control step would have reported.
    pub status: SolverStatus,
    /// Why the structured path handed the QP to Clarabel, if it did.
    pub structured_failure: Option<QpFailure>,
    /// Interior-point iterations (the structured path's plus its fallback's).
    pub iterations: u32,
    /// The state steps `(N + 1) x n` (empty when the QP failed).
    pub dx: Vec<f64>,
    /// The input steps `N x m` (empty when the QP failed).
    pub du: Vec<f64>,
}

const HEADER: &str = "metampc-qp-snapshots/1";
/// At most this many values in one field of a read snapshot (a 32-state, 1000-stage problem
/// has about 10^6), so that a corrupted count cannot make the reader allocate without bound.
const MAX_VALUES: usize = 1 << 22;

fn bad(reason: impl Into<String>) -> MpcError {
    MpcError::Snapshot(reason.into())
}

impl QpSnapshot {
    fn linearization(&self) -> Linearization<'_> {
        Linearization {
            a: &self.a,
            b: &self.b,
            defects: &self.defects,
            xb: &self.xb,
            ub: &self.ub,
            x_ref: &self.x_ref,
            u_ref: &self.u_ref,
            g: &[],
            gx: &[],
            gu: &[],
        }
    }

    /// Checks every length against the problem's dimensions.
    pub fn validate(&self) -> Result<()> {
        let (n, m, h) = (self.ocp.n, self.ocp.m, self.ocp.horizon);
        let expect = [
            ("a", self.a.len(), h * n * n),
            ("b", self.b.len(), h * n * m),
            ("defects", self.defects.len(), h * n),
            ("xb", self.xb.len(), (h + 1) * n),
            ("ub", self.ub.len(), h * m),
            ("x_ref", self.x_ref.len(), (h + 1) * n),
            ("u_ref", self.u_ref.len(), h * m),
            ("dx0", self.dx0.len(), n),
        ];
        for (what, actual, expected) in expect {
            if actual != expected {
                return Err(bad(format!("{what} has {actual} values, the problem needs {expected}")));
            }
        }
        self.settings.validate()
    }

    /// Multiplies every cost term (stage, terminal, input weights, so also the QP's linear
    /// terms) by `factor > 0`: the same minimizer, a scaled objective.
    pub fn scale_cost(&mut self, factor: f64) -> Result<()> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(MpcError::from(metampc_core::InvalidSetting::new(
                "cost scale",
                format!("{factor} must be positive and finite"),
            )));
        }
        let ocp = &mut self.ocp;
        ocp.q.iter_mut().chain(&mut ocp.r).chain(&mut ocp.q_terminal).for_each(|w| *w *= factor);
        Ok(())
    }

    /// Solves the QP in `form` ([`QpForm::Auto`] resolves as the solver would) from a freshly
    /// built backend, as the control step would have.
    pub fn solve(&self, form: QpForm) -> Result<QpSolution> {
        self.validate()?;
        let ocp = &self.ocp;
        let mut qp: Box<dyn QpBackend> = match form.resolve_for(ocp, 0) {
            QpForm::Riccati => Box::new(RiccatiQp::new(ocp, self.settings)?),
            QpForm::Sparse => Box::new(SparseQp::new(ocp, 0, self.settings)?),
            _ => Box::new(CondensedQp::new(ocp, 0, self.settings)?),
        };
        let lin = self.linearization();
        qp.build(ocp, &lin)?;
        let outcome = qp.solve(ocp, &lin, &self.dx0, metampc_core::Deadline(None));
        let status = step_status(&outcome);
        let (mut dx, mut du) = (Vec::new(), Vec::new());
        if status.is_solved() {
            dx = vec![0.0; (ocp.horizon + 1) * ocp.n];
            du = vec![0.0; ocp.horizon * ocp.m];
            let mut slacks = vec![0.0; qp.num_slacks()];
            qp.step(&lin, &self.dx0, &mut dx, &mut du, &mut slacks);
        }
        Ok(QpSolution {
            status,
            structured_failure: outcome.structured_failure,
            iterations: outcome.iterations,
            dx,
            du,
        })
    }

    fn write_body(&self, out: &mut String) -> Result<()> {
        use std::fmt::Write;
        if self.ocp.soft_box.is_some() {
            return Err(bad("a problem with a soft state box has no text form"));
        }
        let o = &self.ocp;
        let s = &self.settings;
        let mut line = |name: &str, values: &[f64]| {
            out.push_str(name);
            for v in values {
                let _ = write!(out, " {v:?}");
            }
            out.push('\n');
        };
        line("dims", &[o.n as f64, o.m as f64, o.horizon as f64, o.rk4_substeps as f64, o.dt]);
        line(
            "settings",
            &[
                s.tolerance,
                f64::from(s.max_iterations),
                f64::from(u8::from(s.clarabel.iterative_refinement)),
                s.time_limit,
                f64::from(u8::from(s.clarabel.equilibrate)),
            ],
        );
        line("q", &o.q);
        line("r", &o.r);
        line("q_terminal", &o.q_terminal);
        line("u_min", &o.u_min);
        line("u_max", &o.u_max);
        match &o.state_box {
            Some(bx) => {
                line("x_min", &bx.lower);
                line("x_max", &bx.upper);
            }
            None => {
                line("x_min", &[]);
                line("x_max", &[]);
            }
        }
        for (name, values) in [
            ("a", &self.a),
            ("b", &self.b),
            ("defects", &self.defects),
            ("xb", &self.xb),
            ("ub", &self.ub),
            ("x_ref", &self.x_ref),
            ("u_ref", &self.u_ref),
            ("dx0", &self.dx0),
        ] {
            line(name, values);
        }
        Ok(())
    }

    /// The text form of `snapshots` (module docs), checksummed.
    pub fn to_text(snapshots: &[QpSnapshot]) -> Result<String> {
        let mut body = String::new();
        for s in snapshots {
            s.write_body(&mut body)?;
        }
        Ok(format!("{HEADER} {} {:016x}\n{body}", snapshots.len(), fnv1a(body.as_bytes())))
    }

    /// Reads the text form, checking the header, the checksum and every length.
    pub fn from_text(text: &str) -> Result<Vec<QpSnapshot>> {
        let (header, body) = text.split_once('\n').ok_or_else(|| bad("no header line"))?;
        let fields: Vec<&str> = header.split_whitespace().collect();
        let [format, count, checksum] = fields[..] else {
            return Err(bad(format!("header `{header}` is not `{HEADER} <count> <checksum>`")));
        };
        if format != HEADER {
            return Err(bad(format!("format `{format}`, expected `{HEADER}`")));
        }
        if checksum != format!("{:016x}", fnv1a(body.as_bytes())) {
            return Err(bad("the checksum does not match the contents: the file is corrupted"));
        }
        let count: usize = count.parse().map_err(|_| bad(format!("count `{count}` is not a number")))?;
        let mut lines = body.lines();
        let mut field = |name: &str| -> Result<Vec<f64>> {
            let line = lines.next().ok_or_else(|| bad(format!("missing field `{name}`")))?;
            let mut parts = line.split(' ');
            if parts.next() != Some(name) {
                return Err(bad(format!("expected field `{name}`, found `{}`", &line[..line.len().min(20)])));
            }
            let mut values = Vec::new();
            for p in parts {
                if values.len() == MAX_VALUES {
                    return Err(bad(format!("field `{name}` has more than {MAX_VALUES} values")));
                }
                values.push(p.parse::<f64>().map_err(|_| bad(format!("`{p}` in `{name}` is not a number")))?);
            }
            Ok(values)
        };
        let mut out = Vec::new();
        for _ in 0..count {
            let dims = field("dims")?;
            let [n, m, horizon, substeps, dt] = dims[..] else {
                return Err(bad("`dims` needs n, m, horizon, rk4 substeps and dt"));
            };
            let size = |v: f64| -> Result<usize> {
                if v.fract() == 0.0 && (0.0..=1e6).contains(&v) {
                    Ok(v as usize)
                } else {
                    Err(bad(format!("dimension {v} is not an integer in [0, 1e6]")))
                }
            };
            let (n, m, horizon, substeps) = (size(n)?, size(m)?, size(horizon)?, size(substeps)?);
            let st = field("settings")?;
            let [tolerance, max_iterations, refinement, time_limit, equilibrate] = st[..] else {
                return Err(bad("`settings` needs five values"));
            };
            let settings = QpSettings {
                tolerance,
                max_iterations: u32::try_from(size(max_iterations)?).map_err(|_| bad("max_iterations"))?,
                time_limit,
                clarabel: ClarabelSettings { iterative_refinement: refinement != 0.0, equilibrate: equilibrate != 0.0 },
            };
            let (q, r, q_terminal) = (field("q")?, field("r")?, field("q_terminal")?);
            let (u_min, u_max) = (field("u_min")?, field("u_max")?);
            let (x_min, x_max) = (field("x_min")?, field("x_max")?);
            let mut builder = Ocp::builder(n, m)
                .horizon(horizon)
                .dt(dt)
                .rk4_substeps(substeps)
                .state_weight(&q)
                .input_weight(&r)
                .terminal_weight(&q_terminal)
                .input_bounds(&u_min, &u_max);
            if !x_min.is_empty() || !x_max.is_empty() {
                builder = builder.state_bounds(&x_min, &x_max);
            }
            let ocp = builder.build()?;
            debug_assert!(ocp.state_box.as_ref().is_none_or(|b: &StateBox| b.lower.len() == n));
            let snapshot = QpSnapshot {
                ocp,
                settings,
                a: field("a")?,
                b: field("b")?,
                defects: field("defects")?,
                xb: field("xb")?,
                ub: field("ub")?,
                x_ref: field("x_ref")?,
                u_ref: field("u_ref")?,
                dx0: field("dx0")?,
            };
            snapshot.validate()?;
            out.push(snapshot);
        }
        Ok(out)
    }
}
