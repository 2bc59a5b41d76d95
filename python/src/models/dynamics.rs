//! `Dynamics` and `ResidualDynamics`, with the methods they share.

use std::sync::Arc;

use metampc::dynamics::{
    CartPole, CartPoleParams, Dynamics, MechanicalSystem, Quadrotor, QuadrotorParams, ResidualDynamics, Rk4, VanDerPol,
    VanDerPolParams,
};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use super::{CallableModel, Model, PyCartPoleParams, PyQuadrotorParams};
use crate::convert::{finite, to_matrix, to_vector, vector};
use crate::errors::{bad_input, config_error, detach_interruptible, dynamics_error};
use crate::nn::PyMlp;

/// Continuous-time dynamics `xdot = f(x, u)`: a built-in model of the paper (analytic
/// Jacobians), or your own as Python callables. Build one with the static constructors; calling
/// it, `dynamics(x, u)`, returns `f(x, u)` of shape `(state_dim,)` (`u` may be omitted when
/// `input_dim` is 0). SI units throughout: m, kg, s, N, rad.
///
/// Threads: one Dynamics serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Dynamics, or put a lock around a shared one.
#[pyclass(module = "metampc._metampc", name = "Dynamics")]
#[derive(Clone)]
pub struct PyDynamics {
    pub(crate) model: Model,
}

/// The nominal model and the float64 network of a learned model, copied out of their Python
/// objects (what `ResidualDynamics`, `Adapter` and `AdaptiveController` are built from).
pub(crate) fn nominal_and_network(
    nominal: &Bound<'_, PyDynamics>,
    mlp: &Bound<'_, PyMlp>,
) -> PyResult<(Model, metampc::nn::Mlp)> {
    let model = crate::errors::shared(nominal)?.model.clone();
    let network = crate::errors::shared(mlp)?.float64()?.clone();
    Ok((model, network))
}

impl PyDynamics {
    fn compiled(model: metampc::dynamics::CompiledModel) -> Self {
        Self { model: Model::Compiled(Box::new(model)) }
    }
}

/// The methods that `Dynamics` and `ResidualDynamics` share (dimensions, `f`, its Jacobians,
/// one RK4 interval) and the class's own (`$extra`), as one `#[pymethods]` block. `$how` ends
/// the summary of `jacobians`; `$what` names the Python callable whose failure is a
/// `SolverError`.
macro_rules! model_methods {
    ($py:ident, jacobians $how:literal, callable $what:literal, { $($extra:tt)* }) => {
        #[pymethods]
        impl $py {
            $($extra)*
            /// The stub's types of the shared members (see `crate::stub`).
            #[classattr]
            fn _stub_model() -> Vec<(&'static str, &'static str)> {
                vec![
                    ("state_dim", "int"),
                    ("input_dim", "int"),
                    ("__call__", "(x: _ArrayLike, u: _ArrayLike | None = None) -> _F64Array"),
                    ("jacobians", "(x: _ArrayLike, u: _ArrayLike | None) -> tuple[_F64Array, _F64Array, _F64Array]"),
                    ("rk4_step", "(x: _ArrayLike, u: _ArrayLike, dt: float, substeps: int) -> tuple[_F64Array, _F64Array, _F64Array]"),
                ]
            }
            /// State dimension.
            #[getter]
            fn state_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
                crate::errors::map_ref(slf, |this| -> usize { this.model.state_dim() })
            }
            /// Input dimension.
            #[getter]
            fn input_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
                crate::errors::map_ref(slf, |this| -> usize { this.model.input_dim() })
            }
            /// `f(x, u)`.
            #[pyo3(signature = (x, u = None))]
            fn __call__<'py>(
                slf: &Bound<'_, Self>,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: Option<&Bound<'py, PyAny>>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyArray1<f64>>> {
                    eval_of(&mut this.model, py, x, u)
                })
            }
            #[doc = concat!("`f(x, u)` with its Jacobians", $how, ".")]
            ///
            /// Arguments:
            ///     x: State, shape `(state_dim,)`.
            ///     u: Input, shape `(input_dim,)`; may be omitted when `input_dim` is 0.
            ///
            /// Returns:
            ///     `(f (n,), df/dx (n, n), df/du (n, m))`.
            ///
            /// Raises:
            ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
            #[doc = concat!("    SolverError: If a Python callable ", $what, " raised or returned the wrong shape.")]
            #[pyo3(signature = (x, u = None))]
            fn jacobians<'py>(
                slf: &Bound<'_, Self>,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: Option<&Bound<'py, PyAny>>,
            ) -> PyResult<Bound<'py, PyTuple>> {
                crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyTuple>> {
                    jacobians_of(&mut this.model, py, x, u)
                })
            }
            /// One interval of the integrator the MPC uses: `substeps` classical RK4 steps of `dt /
            /// substeps`, with the sensitivities of the discrete map.
            ///
            /// Arguments:
            ///     x: State, shape `(state_dim,)`.
            ///     u: Input, shape `(input_dim,)`, held over the interval.
            ///     dt: Interval length (s), > 0.
            ///     substeps: RK4 steps in the interval, >= 1. Default 1.
            ///
            /// Returns:
            ///     `(x+ (n,), A = dx+/dx (n, n), B = dx+/du (n, m))`.
            ///
            /// Raises:
            ///     BadInputError: If a shape or dtype is wrong or a value is not finite.
            ///     ConfigurationError: If `dt` is not positive or `substeps` is 0.
            #[doc = concat!("    SolverError: If a Python callable ", $what, " raised or returned the wrong shape.")]
            #[pyo3(signature = (x, u, dt, substeps = 1))]
            fn rk4_step<'py>(
                slf: &Bound<'_, Self>,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: &Bound<'py, PyAny>,
                #[pyo3(from_py_with = crate::convert::real)] dt: f64,
                #[pyo3(from_py_with = crate::convert::count)] substeps: usize,
            ) -> PyResult<Bound<'py, PyTuple>> {
                crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyTuple>> {
                    rk4_of(&mut this.model, py, x, Some(u), dt, substeps)
                })
            }
        }
    };
}

model_methods! {
    PyDynamics, jacobians "", callable "model", {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            ("van_der_pol", "(mu: float, with_input: bool) -> Dynamics"),
            ("cartpole", "(params: CartPoleParams | None) -> Dynamics"),
            ("cartpole_nominal", "() -> Dynamics"),
            ("quadrotor", "(params: QuadrotorParams | None) -> Dynamics"),
            ("quadrotor_nominal", "() -> Dynamics"),
            ("from_callable", "(f: Callable[[_F64Array, _F64Array], _ArrayLike], state_dim: int, input_dim: int, jacobian: Callable[[_F64Array, _F64Array], tuple[_ArrayLike, _ArrayLike]] | None, velocity_rows: Sequence[int] | None) -> Dynamics"),
            ("from_casadi", "(f: Any, jacobians: bool, cache_dir: str | os.PathLike[str] | None, velocity_rows: Sequence[int] | None, compiler: str | None) -> Dynamics"),
            ("from_library", "(path: str | os.PathLike[str], state_dim: int, input_dim: int, function: str, jacobian: str | None, velocity_rows: Sequence[int] | None, int_width: str) -> Dynamics"),
            ("from_c", "(source: str | bytes, state_dim: int, input_dim: int, function: str, jacobian: str | None, velocity_rows: Sequence[int] | None, int_width: str, cache_dir: str | os.PathLike[str], compiler: str | None, name: str) -> Dynamics"),
            ("velocity_rows", "list[int]"),
        ]
    }
    /// The Van der Pol oscillator, state `[x1, x2]`: `x1' = x2`, `x2' = mu (1 - x1^2) x2 - x1`
    /// (`+ u` with an input).
    ///
    /// Arguments:
    ///     mu: Damping parameter. Default 0.2, the paper's true system.
    ///     with_input: Whether a scalar input enters the second row. Default False (`input_dim` 0).
    ///
    /// Raises:
    ///     ConfigurationError: If `mu` is not finite.
    #[staticmethod]
    #[pyo3(signature = (mu = 0.2, with_input = false))]
    fn van_der_pol(#[pyo3(from_py_with = crate::convert::real)] mu: f64, with_input: bool) -> PyResult<Self> {
        let model = VanDerPol::new(VanDerPolParams { mu, with_input }).map_err(dynamics_error)?;
        Ok(Self { model: Model::VanDerPol(model) })
    }
    /// The cart-pole: state `[p, p', th, th']` (cart position m, its velocity, pole angle rad from
    /// upright, its rate), input the horizontal force on the cart (N).
    ///
    /// Arguments:
    ///     params: The physical parameters. Default `CartPoleParams()`, the paper's true system.
    ///
    /// Raises:
    ///     ConfigurationError: If a parameter is out of its range (already checked when the
    ///         `CartPoleParams` was built).
    #[staticmethod]
    #[pyo3(signature = (params = None))]
    fn cartpole(params: Option<PyCartPoleParams>) -> PyResult<Self> {
        let model = CartPole::new(params.map_or_else(CartPoleParams::default, |p| p.inner)).map_err(dynamics_error)?;
        Ok(Self { model: Model::CartPole(model) })
    }
    /// The paper's nominal cart-pole (every parameter times 0.66).
    #[staticmethod]
    fn cartpole_nominal() -> PyResult<Self> {
        Self::cartpole(Some(CartPoleParams::nominal().into()))
    }
    /// The planar quadrotor: state `[x, x', z, z', th, th']` (horizontal and vertical position m,
    /// their velocities, pitch rad, its rate), inputs the two rotor thrusts `[T1, T2]` (N).
    ///
    /// Arguments:
    ///     params: The physical parameters. Default `QuadrotorParams()`, the paper's true system.
    ///
    /// Raises:
    ///     ConfigurationError: If a parameter is out of its range (already checked when the
    ///         `QuadrotorParams` was built).
    #[staticmethod]
    #[pyo3(signature = (params = None))]
    fn quadrotor(params: Option<PyQuadrotorParams>) -> PyResult<Self> {
        let model = Quadrotor::new(params.map_or_else(QuadrotorParams::default, |p| p.inner)).map_err(dynamics_error)?;
        Ok(Self { model: Model::Quadrotor(model) })
    }
    /// The paper's nominal quadrotor (mass times 0.66, inertia times 0.8).
    #[staticmethod]
    fn quadrotor_nominal() -> PyResult<Self> {
        Self::quadrotor(Some(QuadrotorParams::nominal().into()))
    }
    /// Your own model from Python callables. Without a Jacobian, each linearization costs
    /// `2 (n + m) + 1` calls of `f` (central differences). Python callables run with the GIL held
    /// and cost a few microseconds per call on top of what they compute, so they are several times
    /// slower than a built-in model (measurements: docs/decisions.md, "Python"). An exception in a
    /// callable, or a result of the wrong shape, surfaces as a `SolverError` where the model is
    /// evaluated (a solver's step then reports a fallback instead).
    ///
    /// Arguments:
    ///     f: `f(x, u) -> xdot`, 1-D float64 arrays `(n,)` and `(m,)` in, `(n,)` out.
    ///     state_dim: `n`, >= 1.
    ///     input_dim: `m`, >= 0.
    ///     jacobian: Optional `jacobian(x, u) -> (df/dx (n, n), df/du (n, m))`. Default None
    ///         (central differences).
    ///     velocity_rows: Rows a residual network corrects. Default the second half of the state.
    ///
    /// Raises:
    ///     ConfigurationError: If `state_dim` is 0 or a velocity row is not below it.
    #[staticmethod]
    #[pyo3(signature = (f, state_dim, input_dim, jacobian = None, velocity_rows = None))]
    fn from_callable(
        f: Py<PyAny>,
        #[pyo3(from_py_with = crate::convert::count)] state_dim: usize,
        #[pyo3(from_py_with = crate::convert::count)] input_dim: usize,
        jacobian: Option<Py<PyAny>>,
        #[pyo3(from_py_with = crate::convert::counts_or_none)] velocity_rows: Option<Vec<usize>>,
    ) -> PyResult<Self> {
        if state_dim == 0 {
            return Err(config_error("state_dim must be positive"));
        }
        let rows = velocity_rows.unwrap_or_else(|| (state_dim / 2..state_dim).collect());
        if rows.is_empty() || rows.iter().any(|&r| r >= state_dim) {
            return Err(config_error(format!("velocity_rows {rows:?} must be state indices below {state_dim}")));
        }
        Ok(Self {
            model: Model::Callable(CallableModel {
                f: Arc::new(f),
                jacobian: jacobian.map(Arc::new),
                n: state_dim,
                m: input_dim,
                rows,
            }),
        })
    }

    /// Your own model as a `casadi.Function` `f(x, u) -> xdot` (SX or MX), evaluated natively:
    /// C code for `f` and its exact Jacobians is generated by CasADi, compiled with the system C
    /// compiler (cached by a hash of the code, the compiler and the flags) and run without Python
    /// and without the GIL, as fast as a built-in model. Without a C compiler it falls back to
    /// CasADi's own evaluation through Python (`from_callable`), with a warning saying so and
    /// what it costs. Implemented in `metampc.casadi.from_casadi`.
    ///
    /// Arguments:
    ///     f: A `casadi.Function` with inputs `x` (dense, `n`) and `u` (dense, `m`, may be 0) and
    ///         one output `xdot` (`n`), without free symbols.
    ///     jacobians: Whether to generate the exact Jacobians too. Default True; False uses
    ///         central differences of the compiled `f` (less accurate, for a quick try).
    ///     cache_dir: Where the compiled libraries go. Default `$XDG_CACHE_HOME/metampc/compiled`
    ///         (`~/.cache/metampc/compiled`).
    ///     velocity_rows: Rows a residual network corrects. Default the second half of the state.
    ///     compiler: The C compiler command. Default `$CC`, else `cc`.
    ///
    /// Returns:
    ///     The model.
    ///
    /// Raises:
    ///     CasadiShapeError: If `f` does not have two dense vector inputs and one output of the
    ///         state's size.
    ///     CasadiFreeSymbolsError: If `f` has free symbols.
    ///     ConfigurationError: If `f` is not a `casadi.Function`, or the generated code fails to
    ///         compile.
    #[staticmethod]
    #[pyo3(signature = (f, jacobians = true, cache_dir = None, velocity_rows = None, compiler = None))]
    fn from_casadi(
        py: Python<'_>,
        f: Py<PyAny>,
        jacobians: bool,
        cache_dir: Option<Py<PyAny>>,
        #[pyo3(from_py_with = crate::convert::counts_or_none)] velocity_rows: Option<Vec<usize>>,
        compiler: Option<String>,
    ) -> PyResult<Py<PyAny>> {
        let glue = py.import("metampc.casadi")?.getattr("from_casadi")?;
        Ok(glue.call1((f, jacobians, cache_dir, velocity_rows, compiler))?.unbind())
    }
    /// A model from a shared library of CasADi's generated-code convention (CasADi's or acados'
    /// generated C, compiled): `function(x, u) -> xdot` and optionally
    /// `jacobian(x, u) -> (xdot, df/dx, df/du)` or `-> (df/dx, df/du)`, evaluated natively without
    /// the GIL. Every shape is checked against `state_dim` and `input_dim` at load. Loading runs
    /// the library's initializers: load only code you trust.
    ///
    /// Arguments:
    ///     path: The `.so` file.
    ///     state_dim: `n`, >= 1.
    ///     input_dim: `m`, >= 0.
    ///     function: Name of `(x, u) -> xdot` in the library.
    ///     jacobian: Name of the Jacobian function. Default None (central differences of `function`).
    ///     velocity_rows: Rows a residual network corrects. Default the second half of the state.
    ///     int_width: The code's `casadi_int`: `"i64"` (CasADi's default, `long long`) or `"i32"`
    ///         (acados, `int`). Default `"i64"`.
    ///
    /// Returns:
    ///     The model.
    ///
    /// Raises:
    ///     ConfigurationError: If the library cannot be loaded, a symbol is missing, or a count,
    ///         shape or integer width does not match.
    #[staticmethod]
    #[pyo3(signature = (path, state_dim, input_dim, function, jacobian = None, velocity_rows = None, int_width = "i64"))]
    #[expect(clippy::too_many_arguments, reason = "the keyword arguments of the Python signature")]
    fn from_library(
        py: Python<'_>,
        path: std::path::PathBuf,
        #[pyo3(from_py_with = crate::convert::count)] state_dim: usize,
        #[pyo3(from_py_with = crate::convert::count)] input_dim: usize,
        function: String,
        jacobian: Option<String>,
        #[pyo3(from_py_with = crate::convert::counts_or_none)] velocity_rows: Option<Vec<usize>>,
        int_width: &str,
    ) -> PyResult<Self> {
        let spec = crate::compiled::spec(state_dim, input_dim, function, jacobian, velocity_rows, int_width)?;
        crate::compiled::from_library(py, path, &spec)
            .map(Self::compiled)
    }
    /// A model from C source of CasADi's generated-code convention, compiled with the system C
    /// compiler (`-O3 -fPIC -shared -lm`) into `cache_dir`, keyed by a hash of the source, the
    /// compiler's identity and the flags; an intact cached library is reused, a corrupted or stale
    /// one rebuilt. Then as `from_library`. Ctrl-C stops the compiler.
    ///
    /// Arguments:
    ///     source: The C text (`str` or `bytes`).
    ///     state_dim: `n`, >= 1.
    ///     input_dim: `m`, >= 0.
    ///     function: Name of `(x, u) -> xdot`.
    ///     jacobian: Name of the Jacobian function. Default None (central differences).
    ///     velocity_rows: Rows a residual network corrects. Default the second half of the state.
    ///     int_width: `"i64"` or `"i32"`, as in `from_library`. Default `"i64"`.
    ///     cache_dir: The cache directory (created if missing).
    ///     compiler: The C compiler command. Default `$CC`, else `cc`.
    ///     name: Start of the cached file's name. Default `"model"`.
    ///
    /// Returns:
    ///     The model.
    ///
    /// Raises:
    ///     MetampcIOError: If there is no usable C compiler or the cache cannot be written.
    ///     ConfigurationError: If the source does not compile, or as in `from_library`.
    #[staticmethod]
    #[pyo3(signature = (source, state_dim, input_dim, function, jacobian = None, velocity_rows = None, int_width = "i64", *, cache_dir, compiler = None, name = "model"))]
    #[expect(clippy::too_many_arguments, reason = "the keyword arguments of the Python signature")]
    fn from_c(
        py: Python<'_>,
        source: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = crate::convert::count)] state_dim: usize,
        #[pyo3(from_py_with = crate::convert::count)] input_dim: usize,
        function: String,
        jacobian: Option<String>,
        #[pyo3(from_py_with = crate::convert::counts_or_none)] velocity_rows: Option<Vec<usize>>,
        int_width: &str,
        cache_dir: std::path::PathBuf,
        compiler: Option<String>,
        name: &str,
    ) -> PyResult<Self> {
        let bytes = match source.extract::<String>() {
            Ok(text) => text.into_bytes(),
            Err(_) => source.extract::<Vec<u8>>().map_err(|_| bad_input("source: expected str or bytes"))?,
        };
        let spec = crate::compiled::spec(state_dim, input_dim, function, jacobian, velocity_rows, int_width)?;
        crate::compiled::from_c(py, (bytes, name), &spec, cache_dir, compiler).map(Self::compiled)
    }

    /// Rows of `f` a residual network corrects by default (the accelerations).
    #[getter]
    fn velocity_rows(slf: &Bound<'_, Self>) -> PyResult<Vec<usize>> {
        crate::errors::map_ref(slf, |this| -> Vec<usize> { this.model.velocity_rows().to_vec() })
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::errors::map_ref(slf, |this| -> String {
            let kind = match &this.model {
                Model::VanDerPol(_) => "van_der_pol",
                Model::CartPole(_) => "cartpole",
                Model::Quadrotor(_) => "quadrotor",
                Model::Callable(_) => "callable",
                Model::Compiled(_) => "compiled",
            };
            format!("Dynamics.{kind}(n={}, m={})", this.model.state_dim(), this.model.input_dim())
        })
    }
    }
}

fn xu(model: &dyn Dynamics, x: &Bound<'_, PyAny>, u: Option<&Bound<'_, PyAny>>) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let xv = finite(vector(x, "x", Some(model.state_dim()))?, "x")?;
    let uv = match u {
        Some(u) => finite(vector(u, "u", Some(model.input_dim()))?, "u")?,
        None if model.input_dim() == 0 => Vec::new(),
        None => return Err(bad_input(format!("u: expected shape ({},), got None", model.input_dim()))),
    };
    Ok((xv, uv))
}

/// `f(x, u)` as a numpy vector.
fn eval_of<'py, D: Dynamics>(
    model: &mut D,
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    u: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (xv, uv) = xu(model, x, u)?;
    let mut out = vec![0.0; xv.len()];
    model.eval(&xv, &uv, &mut out).map_err(dynamics_error)?;
    Ok(to_vector(py, out))
}

fn jacobians_of<'py, D: Dynamics>(
    model: &mut D,
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    u: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let (xv, uv) = xu(model, x, u)?;
    let (n, m) = (model.state_dim(), model.input_dim());
    let (mut f, mut a, mut b) = (vec![0.0; n], vec![0.0; n * n], vec![0.0; n * m]);
    model.eval_with_jacobians(&xv, &uv, &mut f, &mut a, &mut b).map_err(dynamics_error)?;
    PyTuple::new(py, [to_vector(py, f).into_any(), to_matrix(py, a, n, n)?, to_matrix(py, b, n, m)?])
}

/// Substeps from which `rk4_step` runs with the GIL released and stops on Ctrl-C (below, a
/// step takes well under a millisecond and a thread per call would cost more than the step).
const LONG_RK4: usize = 256;

fn rk4_of<'py, D: Dynamics + Send>(
    model: &mut D,
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    u: Option<&Bound<'py, PyAny>>,
    dt: f64,
    substeps: usize,
) -> PyResult<Bound<'py, PyTuple>> {
    let (xv, uv) = xu(model, x, u)?;
    let (n, m) = (model.state_dim(), model.input_dim());
    let mut rk4 = Rk4::new(n, m, substeps, 1).map_err(dynamics_error)?;
    let (mut next, mut a, mut b) = (vec![0.0; n], vec![0.0; n * n], vec![0.0; n * m]);
    if substeps < LONG_RK4 {
        rk4.step_with_sensitivities(model, &xv, &uv, dt, &mut next, &mut a, &mut b).map_err(dynamics_error)?;
    } else {
        let out = (&mut next[..], &mut a[..], &mut b[..]);
        detach_interruptible(py, |stop| rk4.step_with_sensitivities_interruptible(model, &xv, &uv, dt, out, stop))?
            .map_err(dynamics_error)?;
    }
    PyTuple::new(py, [to_vector(py, next).into_any(), to_matrix(py, a, n, n)?, to_matrix(py, b, n, m)?])
}

/// The residual model of the paper: `f(x, u) = f_nominal(x, u) + P mlp([x; u])`, the network's
/// outputs added on `rows` of the nominal derivative. The network's input is `[x; u]`, so it
/// has `state_dim + input_dim` inputs and `len(rows)` outputs. New weights are copied in place
/// with `set_weights`. Calling it, `residual(x, u)`, returns `f(x, u)` of shape `(state_dim,)`.
///
/// Threads: one ResidualDynamics serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own ResidualDynamics, or put a lock around a shared one.
///
/// Arguments:
///     nominal: The nominal model (copied in).
///     mlp: The residual network, a float64 `Mlp` (copied in).
///     rows: Rows that receive the network's outputs, distinct and below `state_dim`. Default
///         the nominal model's `velocity_rows`.
///
/// Raises:
///     ConfigurationError: If the network's input width is not `state_dim + input_dim`, its
///         output width is not `len(rows)`, or a row repeats or is out of range.
///     BadInputError: If `mlp` is a float32 network (the MPC computes in float64; pass
///         `mlp.astype("float64")`).
#[pyclass(module = "metampc._metampc", name = "ResidualDynamics")]
pub struct PyResidualDynamics {
    pub(crate) model: ResidualDynamics<Model>,
}

model_methods! {
    PyResidualDynamics, jacobians ", the network's through its input Jacobian", callable "nominal model", {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            ("__new__", "(nominal: Dynamics, mlp: Mlp, rows: Sequence[int] | None) -> ResidualDynamics"),
            ("set_weights", "(params: _ArrayLike) -> None"),
            ("mlp", "Mlp"),
            ("rows", "list[int]"),
            ("residual_enabled", "mut bool"),
        ]
    }
    #[new]
    #[pyo3(signature = (nominal, mlp, rows = None))]
    fn new(
        nominal: &Bound<'_, PyDynamics>,
        mlp: &Bound<'_, PyMlp>,
        #[pyo3(from_py_with = crate::convert::counts_or_none)] rows: Option<Vec<usize>>,
    ) -> PyResult<Self> {
        let (nominal, network) = nominal_and_network(nominal, mlp)?;
        let rows = rows.unwrap_or_else(|| nominal.velocity_rows().to_vec());
        let model = ResidualDynamics::new(nominal, network, &rows).map_err(dynamics_error)?;
        Ok(Self { model })
    }
    /// Copies new weights into the network in place (no reallocation).
    ///
    /// Arguments:
    ///     params: Flat float64 parameters, shape `(num_params,)`.
    ///
    /// Raises:
    ///     BadInputError: If `params` has the wrong length or dtype or is not finite.
    fn set_weights(slf: &Bound<'_, Self>, params: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let p = vector(params, "params", Some(this.model.mlp().architecture().num_params()))?;
            this.model.set_weights(&p).map_err(dynamics_error)
        })
    }
    /// A copy of the residual network.
    #[getter]
    fn mlp(slf: &Bound<'_, Self>) -> PyResult<PyMlp> {
        crate::errors::map_ref(slf, |this| -> PyMlp { PyMlp::wrap(this.model.mlp().clone()) })
    }
    /// Rows that receive the network's outputs.
    #[getter]
    fn rows(slf: &Bound<'_, Self>) -> PyResult<Vec<usize>> {
        crate::errors::map_ref(slf, |this| -> Vec<usize> { this.model.rows().to_vec() })
    }
    /// Whether the residual is added (off: the model is the nominal one).
    #[getter]
    fn get_residual_enabled(slf: &Bound<'_, Self>) -> PyResult<bool> {
        crate::errors::map_ref(slf, |this| -> bool { this.model.residual_enabled() })
    }
    #[setter]
    fn set_residual_enabled(slf: &Bound<'_, Self>, on: bool) -> PyResult<()> {
        crate::errors::map_mut(slf, |this| this.model.set_residual_enabled(on))
    }
    }
}
