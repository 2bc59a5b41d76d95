//! `Ocp`: the problem, its weights and bounds from numpy.

use metampc::dynamics::QuadrotorParams;
use metampc::mpc::{self as mpc, Ocp, SlackPenalty};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::convert::{matrix, to_matrix, to_vector, vector};
use crate::errors::{bad_input, config_error, mpc_error};

/// A square weight given as its diagonal (1-D) or in full (2-D), as row-major data.
fn weight(obj: &Bound<'_, PyAny>, name: &str, dim: usize) -> PyResult<Vec<f64>> {
    metampc::core::limits::dim("weight dimension", dim).map_err(|e| config_error(e.to_string()))?;
    let ndim: usize = obj.getattr("ndim").and_then(|d| d.extract()).unwrap_or(1);
    if ndim == 2 {
        let w = matrix(obj, name, Some(dim))?;
        if w.rows != dim {
            return Err(bad_input(format!("{name}: expected shape ({dim}, {dim}), got ({}, {})", w.rows, w.cols)));
        }
        Ok(w.data)
    } else {
        Ok(mpc::diag(&vector(obj, name, Some(dim))?))
    }
}

/// A box given as two vectors of `dim` entries (`None` for unbounded).
fn bounds(
    lower: Option<&Bound<'_, PyAny>>,
    upper: Option<&Bound<'_, PyAny>>,
    name: &str,
    dim: usize,
) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let lo = match lower {
        Some(l) => vector(l, &format!("{name}_lower"), Some(dim))?,
        None => vec![f64::NEG_INFINITY; dim],
    };
    let hi = match upper {
        Some(u) => vector(u, &format!("{name}_upper"), Some(dim))?,
        None => vec![f64::INFINITY; dim],
    };
    Ok((lo, hi))
}

/// The optimal control problem of the MPC:
///     min  sum_{k<N} (|x_k - r_k|_Q^2 + |u_k - v_k|_R^2) + |x_N - r_N|_{Q_N}^2 + slack penalty
///     s.t. x_{k+1} = RK4(x_k, u_k, dt),  x_0 = measured state,
///          u_lo <= u_k <= u_hi,  x_lo <= x_k <= x_hi and the soft box on k = 1..N,
///
/// with references `r`, `v` set on the solver. Weights are given as their diagonal (1-D) or in
/// full (2-D), symmetric positive semi-definite. A bound of `None` or `+-inf` is absent.
///
/// Arguments:
///     state_dim: `n`, >= 1.
///     input_dim: `m`.
///     state_weight: `Q`, shape `(n,)` or `(n, n)`.
///     input_weight: `R`, shape `(m,)` or `(m, m)`.
///     horizon: Shooting intervals `N`, >= 1. Default 20.
///     dt: Interval length (s), > 0. Default 0.05.
///     rk4_substeps: RK4 steps per interval, >= 1. Default 1.
///     terminal_weight: `Q_N`, shape `(n,)` or `(n, n)`. Default `Q`.
///     input_lower: Lower input bounds `(m,)`. Default unbounded.
///     input_upper: Upper input bounds `(m,)`. Default unbounded.
///     state_lower: Hard lower state bounds `(n,)`. Default none.
///     state_upper: Hard upper state bounds `(n,)`. Default none.
///     soft_state_lower: Soft lower state bounds `(n,)`, violated at a price. Default none.
///     soft_state_upper: Soft upper state bounds `(n,)`. Default none.
///     slack_linear: Price per unit of violation (L1, exact for large enough values), >= 0.
///         Default 1e3.
///     slack_quadratic: Price per squared unit of violation, >= 0 (not both zero). Default 1e3.
///
/// Raises:
///     BadInputError: If a weight or bound has the wrong shape or dtype.
///     ConfigurationError: If the problem is not well posed: `n`, `horizon` or `rk4_substeps`
///         of 0, `dt <= 0`, a weight that is not finite, symmetric and positive semi-definite,
///         a lower bound above its upper bound, or both slack prices zero.
#[pyclass(module = "metampc._metampc", name = "Ocp", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyOcp {
    pub(crate) inner: Ocp,
}

#[pymethods]
impl PyOcp {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            (
                "__new__",
                "(state_dim: int, input_dim: int, state_weight: _ArrayLike, input_weight: _ArrayLike, horizon: int, dt: float, rk4_substeps: int, terminal_weight: _ArrayLike | None, input_lower: _ArrayLike | None, input_upper: _ArrayLike | None, state_lower: _ArrayLike | None, state_upper: _ArrayLike | None, soft_state_lower: _ArrayLike | None, soft_state_upper: _ArrayLike | None, slack_linear: float, slack_quadratic: float) -> Ocp",
            ),
            ("paper_cartpole", "() -> Ocp"),
            ("paper_quadrotor", "() -> Ocp"),
            ("state_dim", "int"),
            ("input_dim", "int"),
            ("horizon", "int"),
            ("dt", "float"),
            ("rk4_substeps", "int"),
            ("state_weight", "_F64Array"),
            ("input_weight", "_F64Array"),
            ("terminal_weight", "_F64Array"),
            ("input_lower", "_F64Array"),
            ("input_upper", "_F64Array"),
        ]
    }
    #[new]
    #[pyo3(signature = (state_dim, input_dim, state_weight, input_weight, *, horizon = 20, dt = 0.05,
        rk4_substeps = 1, terminal_weight = None, input_lower = None, input_upper = None, state_lower = None,
        state_upper = None, soft_state_lower = None, soft_state_upper = None, slack_linear = 1e3,
        slack_quadratic = 1e3))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        #[pyo3(from_py_with = crate::convert::count)] state_dim: usize,
        #[pyo3(from_py_with = crate::convert::count)] input_dim: usize,
        state_weight: &Bound<'_, PyAny>,
        input_weight: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = crate::convert::count)] horizon: usize,
        #[pyo3(from_py_with = crate::convert::real)] dt: f64,
        #[pyo3(from_py_with = crate::convert::count)] rk4_substeps: usize,
        terminal_weight: Option<&Bound<'_, PyAny>>,
        input_lower: Option<&Bound<'_, PyAny>>,
        input_upper: Option<&Bound<'_, PyAny>>,
        state_lower: Option<&Bound<'_, PyAny>>,
        state_upper: Option<&Bound<'_, PyAny>>,
        soft_state_lower: Option<&Bound<'_, PyAny>>,
        soft_state_upper: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::real)] slack_linear: f64,
        #[pyo3(from_py_with = crate::convert::real)] slack_quadratic: f64,
    ) -> PyResult<Self> {
        let (n, m) = (state_dim, input_dim);
        let (u_lo, u_hi) = bounds(input_lower, input_upper, "input", m)?;
        let mut b = Ocp::builder(n, m)
            .horizon(horizon)
            .dt(dt)
            .rk4_substeps(rk4_substeps)
            .state_weight(&weight(state_weight, "state_weight", n)?)
            .input_weight(&weight(input_weight, "input_weight", m)?)
            .input_bounds(&u_lo, &u_hi);
        if let Some(t) = terminal_weight {
            b = b.terminal_weight(&weight(t, "terminal_weight", n)?);
        }
        if state_lower.is_some() || state_upper.is_some() {
            let (lo, hi) = bounds(state_lower, state_upper, "state", n)?;
            b = b.state_bounds(&lo, &hi);
        }
        if soft_state_lower.is_some() || soft_state_upper.is_some() {
            let (lo, hi) = bounds(soft_state_lower, soft_state_upper, "soft_state", n)?;
            b = b.soft_state_bounds(&lo, &hi, SlackPenalty { linear: slack_linear, quadratic: slack_quadratic });
        }
        Ok(Self { inner: b.build().map_err(mpc_error)? })
    }

    /// The paper's cart-pole problem: N = 20 intervals of 0.05 s, `Q = diag(5, 0.1, 5, 0.1)` on
    /// every stage and at the end, `R = 0.1`, force within +-10 N (docs/protocol.md, "Experiments").
    #[staticmethod]
    fn paper_cartpole() -> PyResult<Self> {
        Ok(Self { inner: metampc::experiments::ocps::paper_cartpole().map_err(mpc_error)? })
    }
    /// The paper's quadrotor problem, shared by stabilization and tracking: N = 20 intervals of
    /// 0.05 s, `Q = diag(5, 0.1, 5, 0.1, 0.1, 0.1)` on every stage and at the end,
    /// `R = diag(0.1, 0.1)`, each thrust within [0.05632, 0.29668] N (docs/protocol.md,
    /// "Experiments").
    #[staticmethod]
    fn paper_quadrotor() -> PyResult<Self> {
        Ok(Self { inner: metampc::experiments::ocps::paper_quadrotor(&QuadrotorParams::default()).map_err(mpc_error)? })
    }

    /// State dimension `n`.
    #[getter]
    fn state_dim(&self) -> usize {
        self.inner.state_dim()
    }
    /// Input dimension `m`.
    #[getter]
    fn input_dim(&self) -> usize {
        self.inner.input_dim()
    }
    /// Shooting intervals `N`.
    #[getter]
    fn horizon(&self) -> usize {
        self.inner.horizon()
    }
    /// Interval length in seconds.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt()
    }
    /// RK4 substeps per interval.
    #[getter]
    fn rk4_substeps(&self) -> usize {
        self.inner.rk4_substeps()
    }
    /// `Q` (n, n).
    #[getter]
    fn state_weight<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let n = self.inner.state_dim();
        to_matrix(py, self.inner.state_weight().to_vec(), n, n)
    }
    /// `R` (m, m).
    #[getter]
    fn input_weight<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self.inner.input_dim();
        to_matrix(py, self.inner.input_weight().to_vec(), m, m)
    }
    /// `Q_N` (n, n).
    #[getter]
    fn terminal_weight<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let n = self.inner.state_dim();
        to_matrix(py, self.inner.terminal_weight().to_vec(), n, n)
    }
    /// Lower input bounds.
    #[getter]
    fn input_lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_vector(py, self.inner.input_lower().to_vec())
    }
    /// Upper input bounds.
    #[getter]
    fn input_upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_vector(py, self.inner.input_upper().to_vec())
    }
    fn __repr__(&self) -> String {
        format!(
            "Ocp(state_dim={}, input_dim={}, horizon={}, dt={})",
            self.inner.state_dim(),
            self.inner.input_dim(),
            self.inner.horizon(),
            self.inner.dt()
        )
    }
}
