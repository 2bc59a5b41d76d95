//! `RtiSolver` and the Python path constraint it may hold.

use std::sync::Mutex;

use metampc::dynamics::Dynamics;
use metampc::mpc::{self as mpc, MpcError, PathConstraint, RtiSettings, RtiSolver};
use numpy::PyArray1;
use pyo3::prelude::*;

use super::ocp::PyOcp;
use super::report::{PyQpForm, PySqpReport, PyStepReport};
use super::settings::PyRtiSettings;
use crate::convert::{matrix, per_stage, to_matrix, to_vector, vector};
use crate::errors::{bad_input, mpc_error};
use crate::errors::{detach, detach_interruptible};
use crate::models::{PyDynamics, PyResidualDynamics, SolverModel};

/// User path constraints `g(x, u) <= 0` as a Python callable returning `(g, dg/dx, dg/du)`.
struct CallableConstraint {
    g: Py<PyAny>,
    dim: usize,
    n: usize,
    m: usize,
}

impl PathConstraint for CallableConstraint {
    fn dim(&self) -> usize {
        self.dim
    }
    fn eval(&mut self, x: &[f64], u: &[f64], g: &mut [f64], dgdx: &mut [f64], dgdu: &mut [f64]) -> mpc::Result<()> {
        Python::attach(|py| {
            let fail = |e: PyErr| MpcError::Constraint(e.to_string());
            let r = self.g.call1(py, (to_vector(py, x.to_vec()), to_vector(py, u.to_vec()))).map_err(fail)?;
            let (gv, gx, gu): (Bound<'_, PyAny>, Bound<'_, PyAny>, Bound<'_, PyAny>) = r
                .extract(py)
                .map_err(|_| MpcError::Constraint("the constraint must return (g, dg/dx, dg/du)".into()))?;
            g.copy_from_slice(&vector(&gv, "g", Some(self.dim)).map_err(fail)?);
            let gxm = matrix(&gx, "dg/dx", Some(self.n)).map_err(fail)?;
            if gxm.rows != self.dim {
                return Err(MpcError::Constraint(format!("dg/dx: expected ({}, {}) rows", self.dim, self.n)));
            }
            dgdx.copy_from_slice(&gxm.data);
            if self.m > 0 {
                let gum = matrix(&gu, "dg/du", Some(self.m)).map_err(fail)?;
                if gum.rows != self.dim {
                    return Err(MpcError::Constraint(format!("dg/du: expected ({}, {}) rows", self.dim, self.m)));
                }
                dgdu.copy_from_slice(&gum.data);
            }
            Ok(())
        })
    }
}

/// The real-time-iteration MPC solver: Gauss-Newton SQP with one QP per control step (Diehl's
/// RTI). The QP is solved by a Riccati interior-point method when the problem has only input
/// and hard state boxes (the paper's problems), else by Clarabel (`settings.qp_form`,
/// `last_report.qp_form` says which solved a step).
///
/// Per control step either `step(x)`, or `prepare()` before the measurement arrives and
/// `feedback(x)` after it. Construction allocates everything; the steps allocate nothing but
/// the returned arrays (pass `out=` to `feedback`/`step` to avoid even that). A QP failure is
/// never an exception: the shifted previous plan is returned, clamped to the bounds, and
/// `last_report.status` is `FALLBACK`. The GIL is released while the solver works. Before the
/// first step the plan is all zeros; `initialize` or `set_initial_guess` gives a better start.
///
/// Threads: one RtiSolver serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own RtiSolver, or put a lock around a shared one.
///
/// Arguments:
///     ocp: The problem (copied in).
///     dynamics: A `Dynamics` or a `ResidualDynamics` (copied in; change the residual's weights
///         with `set_weights`).
///     settings: Solver settings. Default `RtiSettings()`.
///     constraint: Optional path constraint `g(x, u) -> (g (c,), dg/dx (c, n), dg/du (c, m))`
///         with `g <= 0` imposed on stages `0..N-1`.
///     constraint_dim: `c`, needed with `constraint`.
///
/// Raises:
///     BadInputError: If `dynamics` is neither model type.
///     ConfigurationError: If a setting is out of its range, the model's dimensions differ
///         from the problem's, or `constraint` comes without a positive `constraint_dim`.
///     SolverError: If the QP solver refuses the problem data.
#[pyclass(module = "metampc._metampc", name = "RtiSolver")]
pub struct PyRtiSolver {
    inner: Mutex<RtiSolver<SolverModel>>,
    n: usize,
    m: usize,
    horizon: usize,
}

impl PyRtiSolver {
    fn solver(&mut self) -> &mut RtiSolver<SolverModel> {
        self.inner.get_mut().unwrap_or_else(|p| p.into_inner())
    }
    /// A trajectory of the solver's, `(N+1, n)` states or `(N, m)` inputs, read by `data`.
    fn trajectory<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        states: bool,
        data: impl FnOnce(&RtiSolver<SolverModel>) -> Vec<f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        crate::errors::with_mut(slf, |this| {
            let (rows, cols) = if states { (this.horizon + 1, this.n) } else { (this.horizon, this.m) };
            to_matrix(py, data(this.solver()), rows, cols)
        })
    }
    /// `f(solver, x0, u)` with the GIL released, on the checked `x0` and `out` (see
    /// [`crate::convert::input_step`]); returns the input written.
    fn input_step<'py, T: Send>(
        &mut self,
        py: Python<'py>,
        x0: &Bound<'py, PyAny>,
        out: Option<Bound<'py, PyArray1<f64>>>,
        f: impl FnOnce(&mut RtiSolver<SolverModel>, &[f64], &mut [f64]) -> mpc::Result<T> + Send,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (n, m) = (self.n, self.m);
        let solver = self.solver();
        let step = |x: &[f64], u: &mut [f64]| detach(py, || f(solver, x, u))?.map_err(mpc_error);
        Ok(crate::convert::input_step(py, (x0, "x0", n), out, m, step)?.0)
    }
}

fn build_solver(
    ocp: &PyOcp,
    dynamics: &Bound<'_, PyAny>,
    constraint: Option<(Py<PyAny>, usize)>,
    settings: RtiSettings,
) -> PyResult<RtiSolver<SolverModel>> {
    let (n, m) = (ocp.inner.state_dim(), ocp.inner.input_dim());
    let model = if let Ok(d) = dynamics.cast::<PyDynamics>() {
        SolverModel::Nominal(crate::errors::shared(d)?.model.clone())
    } else if let Ok(d) = dynamics.cast::<PyResidualDynamics>() {
        SolverModel::Residual(crate::errors::shared(d)?.model.clone())
    } else {
        let got = dynamics.get_type().name()?;
        return Err(bad_input(format!("dynamics: expected Dynamics or ResidualDynamics, got {got}")));
    };
    let ocp = ocp.inner.clone();
    let solver = match constraint {
        Some((g, dim)) => {
            RtiSolver::with_constraint(ocp, model, Box::new(CallableConstraint { g, dim, n, m }), settings)
        }
        None => RtiSolver::new(ocp, model, settings),
    };
    solver.map_err(mpc_error)
}

/// Sets a solver's references from `x_ref` (`(n,)` or `(N+1, n)`) and `u_ref` (`(m,)` or
/// `(N, m)`, unchanged if None), for `RtiSolver` and `AdaptiveController`.
pub(crate) fn set_references<D: metampc::dynamics::Dynamics>(
    solver: &mut RtiSolver<D>,
    (n, m, horizon): (usize, usize, usize),
    x_ref: &Bound<'_, PyAny>,
    u_ref: Option<&Bound<'_, PyAny>>,
) -> PyResult<()> {
    let x = per_stage(x_ref, horizon + 1, n, "x_ref")?;
    let u = u_ref.map(|u| per_stage(u, horizon, m, "u_ref")).transpose()?;
    solver.set_state_reference(&x).map_err(mpc_error)?;
    if let Some(u) = u {
        solver.set_input_reference(&u).map_err(mpc_error)?;
    }
    Ok(())
}

#[pymethods]
impl PyRtiSolver {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            (
                "__new__",
                "(ocp: Ocp, dynamics: Dynamics | ResidualDynamics, settings: RtiSettings | None, constraint: Callable[[_F64Array, _F64Array], tuple[_ArrayLike, _ArrayLike, _ArrayLike]] | None, constraint_dim: int | None) -> RtiSolver",
            ),
            ("ocp", "Ocp"),
            ("qp_form", "QpForm"),
            ("has_residual", "bool"),
            ("prepare", "() -> None"),
            ("feedback", "(x0: _ArrayLike, out: _F64Array | None) -> _F64Array"),
            ("step", "(x0: _ArrayLike, out: _F64Array | None) -> _F64Array"),
            ("solve", "(x0: _ArrayLike) -> SqpReport"),
            ("initialize", "(x0: _ArrayLike, u: _ArrayLike) -> None"),
            ("set_initial_guess", "(states: _ArrayLike, inputs: _ArrayLike) -> None"),
            ("set_reference", "(x_ref: _ArrayLike, u_ref: _ArrayLike | None) -> None"),
            ("state_reference", "_F64Array"),
            ("input_reference", "_F64Array"),
            ("predicted_states", "_F64Array"),
            ("predicted_inputs", "_F64Array"),
            ("slacks", "_F64Array"),
            ("last_report", "StepReport | None"),
            ("input_bound_multipliers", "() -> tuple[_F64Array, _F64Array]"),
            ("set_weights", "(params: _ArrayLike) -> None"),
            ("set_residual_enabled", "(on: bool) -> None"),
            ("model_derivative", "(x: _ArrayLike, u: _ArrayLike) -> _F64Array"),
        ]
    }
    #[new]
    #[pyo3(signature = (ocp, dynamics, settings = None, constraint = None, constraint_dim = None))]
    fn new(
        ocp: &PyOcp,
        dynamics: &Bound<'_, PyAny>,
        settings: Option<PyRtiSettings>,
        constraint: Option<Py<PyAny>>,
        #[pyo3(from_py_with = crate::convert::count_or_none)] constraint_dim: Option<usize>,
    ) -> PyResult<Self> {
        let settings = settings.unwrap_or_default().inner;
        let constraint = match (constraint, constraint_dim) {
            (Some(g), Some(dim)) if dim > 0 => Some((g, dim)),
            (Some(_), _) => {
                return Err(crate::errors::config_error("constraint_dim: a positive count is needed with constraint"));
            }
            (None, _) => None,
        };
        let inner = build_solver(ocp, dynamics, constraint, settings)?;
        Ok(Self {
            inner: Mutex::new(inner),
            n: ocp.inner.state_dim(),
            m: ocp.inner.input_dim(),
            horizon: ocp.inner.horizon(),
        })
    }

    /// The problem.
    #[getter]
    fn ocp(slf: &Bound<'_, Self>) -> PyResult<PyOcp> {
        crate::errors::map_mut(slf, |this| -> PyOcp { PyOcp { inner: this.solver().ocp().clone() } })
    }
    /// The QP form in use (`AUTO` resolved).
    #[getter]
    fn qp_form(slf: &Bound<'_, Self>) -> PyResult<PyQpForm> {
        crate::errors::map_mut(slf, |this| -> PyQpForm { this.solver().qp_form().into() })
    }
    /// Whether the model has a residual network.
    #[getter]
    fn has_residual(slf: &Bound<'_, Self>) -> PyResult<bool> {
        crate::errors::map_mut(slf, |this| -> bool { matches!(this.solver().dynamics(), SolverModel::Residual(_)) })
    }

    /// Preparation phase: move the plan by the warm-start policy, linearize the model along it and
    /// build the QP. Needs no measurement, so it can run while waiting for one.
    ///
    /// Raises:
    ///     BadInputError: If the linearization is not finite (the next `feedback` then falls back).
    ///     SolverError: If the model or path constraint raised (the next `feedback` then falls back).
    fn prepare(slf: &Bound<'_, Self>, py: Python<'_>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let solver = this.solver();
            detach(py, || solver.prepare())?.map_err(mpc_error)
        })
    }
    /// Feedback phase: embed the measured state, solve the QP and return the plan's first input.
    /// A QP failure is not an error: the step falls back and `last_report` says so.
    ///
    /// Arguments:
    ///     x0: Measured state, shape `(n,)`.
    ///     out: Optional float64 array `(m,)` to write the input into (no allocation).
    ///
    /// Returns:
    ///     The input `u0`, shape `(m,)` (`out` itself if given).
    ///
    /// Raises:
    ///     BadInputError: If `x0` or `out` has the wrong shape or dtype, or `x0` is not finite
    ///         (nothing is solved).
    #[pyo3(signature = (x0, out = None))]
    fn feedback<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        x0: &Bound<'py, PyAny>,
        out: Option<Bound<'py, PyArray1<f64>>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::errors::with_mut(slf, |this| this.input_step(py, x0, out, |solver, x, u| solver.feedback(x, u)))
    }
    /// One control step, `prepare()` then `feedback(x0)`. A failed preparation is reported as a
    /// fallback in `last_report`, not raised.
    ///
    /// Arguments:
    ///     x0: Measured state, shape `(n,)`.
    ///     out: Optional float64 array `(m,)` to write the input into (no allocation).
    ///
    /// Returns:
    ///     The input `u0`, shape `(m,)` (`out` itself if given).
    ///
    /// Raises:
    ///     BadInputError: If `x0` or `out` has the wrong shape or dtype, or `x0` is not finite.
    #[pyo3(signature = (x0, out = None))]
    fn step<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        x0: &Bound<'py, PyAny>,
        out: Option<Bound<'py, PyArray1<f64>>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::errors::with_mut(slf, |this| this.input_step(py, x0, out, |solver, x, u| solver.step(x, u)))
    }
    /// Gauss-Newton SQP to convergence from `x0`, with the offline QP settings (for offline use,
    /// e.g. a reference solution). The plan is left in `predicted_states` / `predicted_inputs`.
    ///
    /// Arguments:
    ///     x0: Initial state, shape `(n,)`.
    ///
    /// Returns:
    ///     An `SqpReport`; a QP failure is its status, not an exception.
    ///
    /// Raises:
    ///     BadInputError: If `x0` has the wrong shape or dtype or is not finite.
    ///     SolverError: If the model raised.
    ///     KeyboardInterrupt: On Ctrl-C, between SQP iterations; the plan is that of the last
    ///         finished iteration.
    fn solve(slf: &Bound<'_, Self>, py: Python<'_>, x0: &Bound<'_, PyAny>) -> PyResult<PySqpReport> {
        crate::errors::with_mut(slf, |this| -> PyResult<PySqpReport> {
            let x = vector(x0, "x0", Some(this.n))?;
            let solver = this.solver();
            let report = detach_interruptible(py, |stop| solver.solve_interruptible(&x, stop))?;
            Ok(report.map_err(mpc_error)?.into())
        })
    }
    /// Initializes the plan of a new episode as `settings.initial_plan` says: `x0` at every
    /// stage (`HOLD`, the default), or the solver's model simulated from `x0` under the input
    /// guess (`ROLLOUT`; where the simulation fails or overflows, the plan holds its last
    /// finite state), or the plan of `set_initial_guess` (`GUESS`). Inputs are the guess
    /// clamped to the box.
    ///
    /// Arguments:
    ///     x0: Initial state, shape `(n,)`.
    ///     u: The input guess, shape `(m,)`.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
    fn initialize(slf: &Bound<'_, Self>, x0: &Bound<'_, PyAny>, u: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let (x, uv) = (vector(x0, "x0", Some(this.n))?, vector(u, "u", Some(this.m))?);
            this.solver().initialize(&x, &uv).map_err(mpc_error)
        })
    }
    /// Sets the plan the next `prepare()` linearizes along.
    ///
    /// Arguments:
    ///     states: States, shape `(N+1, n)`.
    ///     inputs: Inputs, shape `(N, m)`.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
    fn set_initial_guess(slf: &Bound<'_, Self>, states: &Bound<'_, PyAny>, inputs: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let (n, m, h) = (this.n, this.m, this.horizon);
            let xs = matrix(states, "states", Some(n))?;
            crate::convert::expect_rows(&xs, "states", h + 1)?;
            let us = matrix(inputs, "inputs", Some(m))?;
            crate::convert::expect_rows(&us, "inputs", h)?;
            this.solver().set_initial_guess(&xs.data, &us.data).map_err(mpc_error)
        })
    }
    /// Sets the references the cost tracks, used from the next `prepare()`.
    ///
    /// Arguments:
    ///     x_ref: State reference: shape `(n,)` for every stage or `(N+1, n)` per stage.
    ///     u_ref: Input reference: shape `(m,)` or `(N, m)`. Default unchanged (zeros at first).
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
    #[pyo3(signature = (x_ref, u_ref = None))]
    fn set_reference(
        slf: &Bound<'_, Self>,
        x_ref: &Bound<'_, PyAny>,
        u_ref: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| {
            let (n, m, h) = (this.n, this.m, this.horizon);
            set_references(this.solver(), (n, m, h), x_ref, u_ref)
        })
    }
    /// State reference (N+1, n).
    #[getter]
    fn state_reference<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Self::trajectory(slf, py, true, |s| s.state_reference().to_vec())
    }
    /// Input reference (N, m).
    #[getter]
    fn input_reference<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Self::trajectory(slf, py, false, |s| s.input_reference().to_vec())
    }
    /// Predicted states of the last plan (N+1, n).
    #[getter]
    fn predicted_states<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Self::trajectory(slf, py, true, |s| s.predicted_states().to_vec())
    }
    /// Inputs of the last plan (N, m).
    #[getter]
    fn predicted_inputs<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Self::trajectory(slf, py, false, |s| s.predicted_inputs().to_vec())
    }
    /// Slacks of the soft state box (N, number of soft components).
    #[getter]
    fn slacks<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyAny>> {
            let h = this.horizon;
            let (data, cols) = {
                let s = this.solver();
                (s.slacks().to_vec(), s.soft_components().len())
            };
            to_matrix(py, data, h, cols)
        })
    }
    /// Report of the last control step (`None` before the first).
    #[getter]
    fn last_report(slf: &Bound<'_, Self>) -> PyResult<Option<PyStepReport>> {
        crate::errors::map_mut(slf, |this| -> Option<PyStepReport> {
            this.solver().last_report().copied().map(Into::into)
        })
    }
    /// The multipliers of the input box in the last QP (>= 0, zero where a bound is inactive).
    ///
    /// Returns:
    ///     `(upper, lower)`, each of shape `(N, m)`.
    fn input_bound_multipliers<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        crate::errors::with_mut(slf, |this| -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
            let (m, h) = (this.m, this.horizon);
            let (mut up, mut lo) = (vec![0.0; h * m], vec![0.0; h * m]);
            this.solver().input_bound_multipliers(&mut up, &mut lo).map_err(mpc_error)?;
            Ok((to_matrix(py, up, h, m)?, to_matrix(py, lo, h, m)?))
        })
    }
    /// Copies new weights into the solver's residual network in place; the next `prepare()`
    /// linearizes with them.
    ///
    /// Arguments:
    ///     params: Flat float64 parameters, shape `(num_params,)`.
    ///
    /// Raises:
    ///     ConfigurationError: If the solver's model has no residual network.
    ///     BadInputError: If `params` has the wrong length or dtype or is not finite.
    fn set_weights(slf: &Bound<'_, Self>, params: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let Some(residual) = this.solver().dynamics_mut().residual_mut() else {
                return Err(crate::errors::config_error("set_weights: this solver's model has no residual network"));
            };
            let p = vector(params, "params", Some(residual.mlp().architecture().num_params()))?;
            residual.set_weights(&p).map_err(crate::errors::dynamics_error)
        })
    }
    /// Turns the residual network on or off (off: the nominal model alone).
    ///
    /// Arguments:
    ///     on: Whether the residual is added.
    ///
    /// Raises:
    ///     ConfigurationError: If the solver's model has no residual network.
    fn set_residual_enabled(slf: &Bound<'_, Self>, on: bool) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let Some(residual) = this.solver().dynamics_mut().residual_mut() else {
                return Err(crate::errors::config_error(
                    "set_residual_enabled: this solver's model has no residual network",
                ));
            };
            residual.set_residual_enabled(on);
            Ok(())
        })
    }
    /// Evaluates the solver's own copy of the model.
    ///
    /// Arguments:
    ///     x: State, shape `(n,)`.
    ///     u: Input, shape `(m,)`.
    ///
    /// Returns:
    ///     `f(x, u)`, shape `(n,)`.
    ///
    /// Raises:
    ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
    ///     SolverError: If a Python callable model raised.
    fn model_derivative<'py>(
        slf: &Bound<'_, Self>,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyArray1<f64>>> {
            let (xv, uv) = (vector(x, "x", Some(this.n))?, vector(u, "u", Some(this.m))?);
            let mut out = vec![0.0; this.n];
            this.solver().dynamics_mut().eval(&xv, &uv, &mut out).map_err(crate::errors::dynamics_error)?;
            Ok(to_vector(py, out))
        })
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::errors::map_mut(slf, |this| -> String {
            let kind =
                if matches!(this.solver().dynamics(), SolverModel::Residual(_)) { "residual" } else { "nominal" };
            format!("RtiSolver(n={}, m={}, horizon={}, model={kind})", this.n, this.m, this.horizon)
        })
    }
}
