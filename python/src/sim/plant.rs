//! `Plant`: the rapier and analytic plants, and any `Dynamics` integrated by RK4.

use std::sync::Mutex;

use metampc::dynamics::QuadrotorParams;
use metampc::sim::{AnalyticPlant, CartPoleConfig, Plant, PlantSettings, RapierCartPole, RapierQuadrotor};
use numpy::PyArray1;
use pyo3::prelude::*;

use super::settings::{PyPlantSettings, PyStepOutcome, outcome};
use crate::convert::{to_vector, vector};
use crate::errors::detach;
use crate::errors::sim_error;
use crate::models::{PyCartPoleParams, PyDynamics, PyQuadrotorParams};

/// A simulated system stepped at the control rate (zero-order hold over `substeps` physics
/// steps): the rapier cart-pole and quadrotor of the paper, their analytic twins, the Van der
/// Pol oscillator, or any `Dynamics` integrated by RK4. Build one with the static constructors,
/// `reset` it, then `step` it; once the episode has ended (`status` not `RUNNING`), `step`
/// raises until the next `reset`.
///
/// Threads: one Plant serves one thread at a time. Its long calls release the GIL, so another
/// thread calling it, or reading it, while such a call runs gets `ConcurrentUseError`; give each
/// thread its own Plant, or put a lock around a shared one.
#[pyclass(module = "metampc._metampc", name = "Plant")]
pub struct PyPlant {
    inner: Mutex<Box<dyn Plant>>,
    kind: &'static str,
}

impl PyPlant {
    fn wrap(plant: Box<dyn Plant>, kind: &'static str) -> Self {
        Self { inner: Mutex::new(plant), kind }
    }
    fn plant(&mut self) -> &mut Box<dyn Plant> {
        self.inner.get_mut().unwrap_or_else(|p| p.into_inner())
    }
}

fn settings_or_default(settings: Option<PyPlantSettings>) -> PlantSettings {
    settings.map(Into::into).unwrap_or_default()
}

#[pymethods]
impl PyPlant {
    /// The stub's types of the members (see `crate::stub`).
    #[classattr]
    fn _stub_types() -> Vec<(&'static str, &'static str)> {
        vec![
            (
                "rapier_cartpole",
                "(params: CartPoleParams | None, force_limit: float | None, cart_friction: float | None, pole_damping: float | None, settings: PlantSettings | None) -> Plant",
            ),
            ("rapier_quadrotor", "(params: QuadrotorParams | None, settings: PlantSettings | None) -> Plant"),
            (
                "analytic_cartpole",
                "(params: CartPoleParams | None, force_limit: float | None, settings: PlantSettings | None) -> Plant",
            ),
            ("analytic_quadrotor", "(params: QuadrotorParams | None, settings: PlantSettings | None) -> Plant"),
            ("van_der_pol", "(mu: float, settings: PlantSettings | None) -> Plant"),
            (
                "from_simulator",
                "(simulator: Any, state_dim: int, input_lower: Sequence[float], input_upper: Sequence[float], settings: PlantSettings | None) -> Plant",
            ),
            (
                "from_dynamics",
                "(dynamics: Dynamics, input_lower: Sequence[float] | None, input_upper: Sequence[float] | None, settings: PlantSettings | None) -> Plant",
            ),
            ("state_dim", "int"),
            ("input_dim", "int"),
            ("input_bounds", "tuple[_F64Array, _F64Array]"),
            ("settings", "PlantSettings"),
            ("reset", "(x0: _ArrayLike) -> None"),
            ("step", "(u: _ArrayLike) -> StepOutcome"),
            ("rollout", "(inputs: _ArrayLike) -> _F64Array"),
            ("state", "_F64Array"),
            ("measure", "() -> _F64Array"),
            ("time", "float"),
            ("status", "StepOutcome"),
            ("reseed_noise", "(seed: int) -> None"),
        ]
    }
    /// The cart-pole simulated by rapier2d, a prismatic-revolute multibody; state
    /// `[p, p', th, th']`, input the force on the cart (N). The defaults are the paper's true system
    /// with a 10 N force limit and no friction.
    ///
    /// Arguments:
    ///     params: The physical parameters. Default `CartPoleParams()`, the paper's true system.
    ///     force_limit: Largest force magnitude (N), > 0; larger inputs are saturated. Default 10.
    ///     cart_friction: Viscous friction of the cart (N s/m), >= 0. Default 0.
    ///     pole_damping: Viscous damping of the pole's joint (N m s/rad), >= 0. Default 0.
    ///     settings: Timing, noise and episode box. Default `PlantSettings()`.
    ///
    /// Raises:
    ///     ConfigurationError: If a parameter or setting is out of its range.
    ///     BadInputError: If `settings` has a noise or box of the wrong length.
    #[staticmethod]
    #[pyo3(signature = (*, params = None, force_limit = None, cart_friction = None, pole_damping = None, settings = None))]
    fn rapier_cartpole(
        params: Option<PyCartPoleParams>,
        #[pyo3(from_py_with = crate::convert::real_or_none)] force_limit: Option<f64>,
        #[pyo3(from_py_with = crate::convert::real_or_none)] cart_friction: Option<f64>,
        #[pyo3(from_py_with = crate::convert::real_or_none)] pole_damping: Option<f64>,
        settings: Option<PyPlantSettings>,
    ) -> PyResult<Self> {
        let d = CartPoleConfig::default();
        let config = CartPoleConfig {
            params: params.map_or(d.params, |p| p.inner),
            force_limit: force_limit.unwrap_or(d.force_limit),
            cart_friction: cart_friction.unwrap_or(d.cart_friction),
            pole_damping: pole_damping.unwrap_or(d.pole_damping),
        };
        let plant = RapierCartPole::new(config, settings_or_default(settings)).map_err(sim_error)?;
        Ok(Self::wrap(Box::new(plant), "rapier_cartpole"))
    }
    /// The planar quadrotor simulated by rapier2d, a rigid body with two rotor forces; state
    /// `[x, x', z, z', th, th']`, inputs the thrusts `[T1, T2]` (N), saturated to their bounds. The
    /// defaults are the paper's true system.
    ///
    /// Arguments:
    ///     params: The physical parameters. Default `QuadrotorParams()`, the paper's true system.
    ///     settings: Timing, noise and episode box. Default `PlantSettings()`.
    ///
    /// Raises:
    ///     ConfigurationError: If a parameter or setting is out of its range.
    ///     BadInputError: If `settings` has a noise or box of the wrong length.
    #[staticmethod]
    #[pyo3(signature = (*, params = None, settings = None))]
    fn rapier_quadrotor(params: Option<PyQuadrotorParams>, settings: Option<PyPlantSettings>) -> PyResult<Self> {
        let params = params.map_or_else(QuadrotorParams::default, |p| p.inner);
        let plant = RapierQuadrotor::new(params, settings_or_default(settings)).map_err(sim_error)?;
        Ok(Self::wrap(Box::new(plant), "rapier_quadrotor"))
    }
    /// The analytic twin of `rapier_cartpole`: the paper's cart-pole equations (no friction)
    /// integrated by RK4 at the physics rate. The tests check that the two agree.
    ///
    /// Arguments:
    ///     params: The physical parameters. Default `CartPoleParams()`, the paper's true system.
    ///     force_limit: Largest force magnitude (N), > 0. Default 10.
    ///     settings: Timing, noise and episode box. Default `PlantSettings()`.
    ///
    /// Raises:
    ///     ConfigurationError: If a parameter or setting is out of its range.
    ///     BadInputError: If `settings` has a noise or box of the wrong length.
    #[staticmethod]
    #[pyo3(signature = (*, params = None, force_limit = None, settings = None))]
    fn analytic_cartpole(
        params: Option<PyCartPoleParams>,
        #[pyo3(from_py_with = crate::convert::real_or_none)] force_limit: Option<f64>,
        settings: Option<PyPlantSettings>,
    ) -> PyResult<Self> {
        let d = CartPoleConfig::default();
        let config = CartPoleConfig {
            params: params.map_or(d.params, |p| p.inner),
            force_limit: force_limit.unwrap_or(d.force_limit),
            ..d
        };
        let plant = AnalyticPlant::cartpole(&config, settings_or_default(settings)).map_err(sim_error)?;
        Ok(Self::wrap(Box::new(plant), "analytic_cartpole"))
    }
    /// The analytic twin of `rapier_quadrotor`: the quadrotor equations integrated by RK4 at the
    /// physics rate.
    ///
    /// Arguments:
    ///     params: The physical parameters. Default `QuadrotorParams()`, the paper's true system.
    ///     settings: Timing, noise and episode box. Default `PlantSettings()`.
    ///
    /// Raises:
    ///     ConfigurationError: If a parameter or setting is out of its range.
    ///     BadInputError: If `settings` has a noise or box of the wrong length.
    #[staticmethod]
    #[pyo3(signature = (*, params = None, settings = None))]
    fn analytic_quadrotor(params: Option<PyQuadrotorParams>, settings: Option<PyPlantSettings>) -> PyResult<Self> {
        let params = params.map_or_else(QuadrotorParams::default, |p| p.inner);
        let plant = AnalyticPlant::quadrotor(params, settings_or_default(settings)).map_err(sim_error)?;
        Ok(Self::wrap(Box::new(plant), "analytic_quadrotor"))
    }
    /// The Van der Pol oscillator without input, integrated by RK4 at the physics rate (step it
    /// with an empty input).
    ///
    /// Arguments:
    ///     mu: Damping parameter. Default 0.3.
    ///     settings: Timing, noise and episode box. Default `PlantSettings()`.
    ///
    /// Raises:
    ///     ConfigurationError: If `mu` is not finite or a setting is out of its range.
    ///     BadInputError: If `settings` has a noise or box of the wrong length.
    #[staticmethod]
    #[pyo3(signature = (mu = 0.3, settings = None))]
    fn van_der_pol(
        #[pyo3(from_py_with = crate::convert::real)] mu: f64,
        settings: Option<PyPlantSettings>,
    ) -> PyResult<Self> {
        let plant = AnalyticPlant::van_der_pol(mu, settings_or_default(settings)).map_err(sim_error)?;
        Ok(Self::wrap(Box::new(plant), "van_der_pol"))
    }
    /// Any `Dynamics` (built-in or a Python callable) integrated by RK4 at the physics rate.
    ///
    /// Arguments:
    ///     dynamics: The model (copied in).
    ///     input_lower: Actuator lower limits, `input_dim` values. Default none.
    ///     input_upper: Actuator upper limits, `input_dim` values. Default none.
    ///     settings: Timing, noise and episode box. Default `PlantSettings()`.
    ///
    /// Raises:
    ///     ConfigurationError: If a setting is out of its range or a lower limit exceeds its upper.
    ///     BadInputError: If a limit, noise or box has the wrong length.
    #[staticmethod]
    #[pyo3(signature = (dynamics, input_lower = None, input_upper = None, settings = None))]
    fn from_dynamics(
        dynamics: &Bound<'_, PyDynamics>,
        #[pyo3(from_py_with = crate::convert::reals_or_none)] input_lower: Option<Vec<f64>>,
        #[pyo3(from_py_with = crate::convert::reals_or_none)] input_upper: Option<Vec<f64>>,
        settings: Option<PyPlantSettings>,
    ) -> PyResult<Self> {
        let dynamics = crate::errors::shared(dynamics)?;
        let dynamics = &*dynamics;
        use metampc::dynamics::Dynamics;
        let m = dynamics.model.input_dim();
        let lower = input_lower.unwrap_or_else(|| vec![f64::NEG_INFINITY; m]);
        let upper = input_upper.unwrap_or_else(|| vec![f64::INFINITY; m]);
        let plant = AnalyticPlant::new(dynamics.model.clone(), lower, upper, settings_or_default(settings))
            .map_err(sim_error)?;
        Ok(Self::wrap(Box::new(plant), "analytic"))
    }
    /// A plant driving a Python simulator (a user's MuJoCo or PyBullet scene): any object with
    /// a float `control_period`, `reset(x0)`, `step(u)` and `measure()` (the true state), the
    /// protocol `metampc.plants.SimulatorPlant`. This plant saturates the input, adds the seeded
    /// noise of `settings` to `measure()` and ends the episode on a non-finite state or one
    /// outside the box; the simulator's own physics steps are its business.
    ///
    /// Arguments:
    ///     simulator: The object (kept, called with the GIL held).
    ///     state_dim: Length of the state `measure()` returns.
    ///     input_lower: Actuator lower limits, `input_dim` values.
    ///     input_upper: Actuator upper limits, `input_dim` values.
    ///     settings: Timing, noise and episode box; its control period must be the
    ///         simulator's. Default `PlantSettings()`.
    ///
    /// Raises:
    ///     ConfigurationError: If the control periods differ or a limit exceeds its upper.
    ///     SolverError: If `simulator` has no float `control_period`. Later, on `reset` or
    ///         `step`: if the simulator raised (the message holds its traceback).
    ///     BadInputError: Later: if `measure()` returns a state of the wrong length.
    #[staticmethod]
    #[pyo3(signature = (simulator, state_dim, input_lower, input_upper, settings = None))]
    fn from_simulator(
        py: Python<'_>,
        simulator: Py<PyAny>,
        #[pyo3(from_py_with = crate::convert::count)] state_dim: usize,
        #[pyo3(from_py_with = crate::convert::reals)] input_lower: Vec<f64>,
        #[pyo3(from_py_with = crate::convert::reals)] input_upper: Vec<f64>,
        settings: Option<PyPlantSettings>,
    ) -> PyResult<Self> {
        let plant = crate::external::simulator_plant(
            py,
            simulator,
            state_dim,
            input_lower,
            input_upper,
            settings_or_default(settings),
        )
        .map_err(sim_error)?;
        Ok(Self::wrap(plant, "simulator"))
    }

    /// State dimension.
    #[getter]
    fn state_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_mut(slf, |this| -> usize { this.plant().state_dim() })
    }
    /// Input dimension.
    #[getter]
    fn input_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        crate::errors::map_mut(slf, |this| -> usize { this.plant().input_dim() })
    }
    /// Actuator limits `(lower, upper)`.
    #[getter]
    fn input_bounds<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<crate::convert::VectorPair<'py>> {
        crate::errors::map_mut(slf, |this| -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
            let (lo, hi) = this.plant().input_bounds();
            let (lo, hi) = (lo.to_vec(), hi.to_vec());
            (to_vector(py, lo), to_vector(py, hi))
        })
    }
    /// The plant's settings (a copy).
    #[getter]
    fn settings(slf: &Bound<'_, Self>) -> PyResult<PyPlantSettings> {
        crate::errors::map_mut(slf, |this| -> PyPlantSettings { this.plant().settings().clone().into() })
    }
    /// Starts an episode: the plant in state `x0` at time zero, status `RUNNING` (unless `x0` is
    /// already outside the episode box).
    ///
    /// Arguments:
    ///     x0: Initial state, shape `(state_dim,)`.
    ///
    /// Raises:
    ///     BadInputError: If `x0` has the wrong shape or dtype or is not finite.
    fn reset(slf: &Bound<'_, Self>, x0: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::errors::with_mut(slf, |this| -> PyResult<()> {
            let n = this.plant().state_dim();
            let x = vector(x0, "x0", Some(n))?;
            this.plant().reset(&x).map_err(sim_error)
        })
    }
    /// Holds `u`, saturated to the actuator limits, for one control period.
    ///
    /// Arguments:
    ///     u: Input, shape `(input_dim,)`.
    ///
    /// Returns:
    ///     A `StepOutcome`: whether `u` was saturated and the episode's status after the step.
    ///
    /// Raises:
    ///     BadInputError: If `u` has the wrong shape or dtype or is not finite.
    ///     SolverError: If the episode has already ended (reset first).
    fn step(slf: &Bound<'_, Self>, py: Python<'_>, u: &Bound<'_, PyAny>) -> PyResult<PyStepOutcome> {
        crate::errors::with_mut(slf, |this| -> PyResult<PyStepOutcome> {
            let m = this.plant().input_dim();
            let uv = vector(u, "u", Some(m))?;
            let plant = this.plant();
            let o = detach(py, || plant.step(&uv))?.map_err(sim_error)?;
            Ok(outcome(o.saturated, o.status))
        })
    }
    /// Holds each row of `inputs` for one control period in turn, with the GIL released.
    ///
    /// Arguments:
    ///     inputs: Inputs, shape `(steps, input_dim)`.
    ///
    /// Returns:
    ///     The true states after each step, shape `(steps, state_dim)`; fewer rows if the episode
    ///     ended on the way (its last row is the state that ended it).
    ///
    /// Raises:
    ///     BadInputError: If `inputs` has the wrong shape or dtype or a row is not finite.
    ///     SolverError: If the episode had already ended.
    fn rollout<'py>(slf: &Bound<'_, Self>, py: Python<'py>, inputs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyAny>> {
            let (n, m) = (this.plant().state_dim(), this.plant().input_dim());
            let us = crate::convert::matrix(inputs, "inputs", Some(m))?;
            let plant = this.plant();
            let states = detach(py, || {
                let mut states = Vec::with_capacity(us.rows * n);
                for row in us.data.chunks(m.max(1)).take(us.rows) {
                    let o = plant.step(&row[..m])?;
                    states.extend_from_slice(plant.state());
                    if !o.status.is_running() {
                        break;
                    }
                }
                Ok::<_, metampc::sim::SimError>(states)
            })?
            .map_err(sim_error)?;
            let rows = states.len() / n;
            crate::convert::to_matrix(py, states, rows, n)
        })
    }
    /// The true state.
    #[getter]
    fn state<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::errors::map_mut(slf, |this| -> Bound<'py, PyArray1<f64>> {
            to_vector(py, this.plant().state().to_vec())
        })
    }
    /// What a sensor reads: the true state plus the seeded Gaussian measurement noise of the
    /// settings (none by default). Each call draws new noise.
    ///
    /// Returns:
    ///     The measurement, shape `(state_dim,)`.
    fn measure<'py>(slf: &Bound<'_, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::errors::with_mut(slf, |this| -> PyResult<Bound<'py, PyArray1<f64>>> {
            let n = this.plant().state_dim();
            let mut y = vec![0.0; n];
            this.plant().measure(&mut y).map_err(sim_error)?;
            Ok(to_vector(py, y))
        })
    }
    /// Time since the last reset (s).
    #[getter]
    fn time(slf: &Bound<'_, Self>) -> PyResult<f64> {
        crate::errors::map_mut(slf, |this| -> f64 { this.plant().time() })
    }
    /// The episode's status.
    #[getter]
    fn status(slf: &Bound<'_, Self>) -> PyResult<PyStepOutcome> {
        crate::errors::map_mut(slf, |this| -> PyStepOutcome { outcome(false, this.plant().status()) })
    }
    /// Restarts the measurement noise from `seed` (the experiments reseed it per trial).
    ///
    /// Arguments:
    ///     seed: The new seed.
    ///
    /// Raises:
    ///     TypeError: If `seed` is not an integer (OverflowError if negative).
    fn reseed_noise(slf: &Bound<'_, Self>, #[pyo3(from_py_with = crate::convert::seed)] seed: u64) -> PyResult<()> {
        crate::errors::map_mut(slf, |this| this.plant().reseed_noise(seed))
    }
    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::errors::map_mut(slf, |this| -> String {
            let kind = this.kind;
            format!("Plant.{kind}(n={}, m={})", this.plant().state_dim(), this.plant().input_dim())
        })
    }
}
