"""The paper's plants as gymnasium environments.

Importing this module registers them (gymnasium also finds them through the ``gymnasium.envs``
entry point of the wheel)::

    import gymnasium as gym
    import metampc.envs  # noqa: F401

    env = gym.make("metampc/CartPole-v0", cart_mass=1.5)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

| id | plant | observation | action | episode |
|---|---|---|---|---|
| ``metampc/CartPole-v0`` | rapier cart-pole | ``[p, p', th, th']`` | force in [-10, 10] N | 500 steps (10 s) |
| ``metampc/Quadrotor-v0`` | rapier 2D quadrotor, hold ``[0, 0, 1, 0, 0, 0]`` | 6 states | two thrusts | 500 steps (10 s) |
| ``metampc/QuadrotorTrack-v0`` | the same, follow the circle | 6 states + 6 reference | two thrusts | 750 steps (15 s) |
| ``metampc/VanDerPol-v0`` | Van der Pol with an input on the acceleration | 2 states | force in [-1, 1] | 500 steps (10 s) |

Every step holds the action for one control period (50 Hz by default) while the physics takes
``substeps`` steps. The reward is the negative stage cost of the paper's MPC,
``-(|x - x_ref|_Q^2 + |u - u_ref|_R^2)``. The observation space is the plant's episode box;
an episode terminates when the state leaves it (the cart off its track, the quadrotor far away) and is truncated by the
registered step limit. Physical parameters are keyword arguments (a task of
``metampc.cartpole_tasks()`` can be passed as ``**task``); ``noise_std`` adds seeded
measurement noise; ``analytic=True`` integrates the paper's equations instead of rapier.

``reset(seed=...)`` draws the initial state from the experiment's distribution with the
environment's generator; ``reset(options={"trial": k})`` uses trial ``k``'s initial state
exactly as the Rust experiments do, and ``options={"initial_state": x0}`` sets it.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from metampc._metampc import (
    CartPoleParams,
    Dynamics,
    InitialStateDistribution,
    Ocp,
    Plant,
    PlantSettings,
    QuadrotorParams,
    Trial,
    circle_reference,
)

F64 = np.float64
_CARTPOLE_BOX = ([-10.0, -50.0, -100.0, -100.0], [10.0, 50.0, 100.0, 100.0])
_QUADROTOR_BOX = ([-20.0, -50.0, -20.0, -50.0, -50.0, -500.0], [20.0, 50.0, 20.0, 50.0, 50.0, 500.0])
_VDP_BOX = ([-50.0, -50.0], [50.0, 50.0])


class _PlantEnv(gym.Env[np.ndarray, np.ndarray]):
    """A ``Plant`` behind the gymnasium API (the subclasses say which)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        plant: Plant,
        initial_states: InitialStateDistribution,
        box: tuple[list[float], list[float]],
        state_weight: np.ndarray,
        input_weight: np.ndarray,
        input_reference: np.ndarray,
    ) -> None:
        self._plant = plant
        self._initial_states = initial_states
        self._q = np.asarray(state_weight, dtype=F64)
        self._r = np.asarray(input_weight, dtype=F64)
        self._u_ref = np.asarray(input_reference, dtype=F64)
        lower, upper = plant.input_bounds
        self._u_low, self._u_high = lower.astype(F64), upper.astype(F64)
        self.action_space = spaces.Box(low=self._u_low, high=self._u_high, dtype=F64)
        low, high = np.asarray(box[0], dtype=F64), np.asarray(box[1], dtype=F64)
        if self._observation_width() > low.size:  # the reference stays inside the box too
            low, high = np.concatenate([low, low]), np.concatenate([high, high])
        self.observation_space = spaces.Box(low=low, high=high, dtype=F64)
        self._last_obs = np.zeros(low.size, dtype=F64)

    def _observation_width(self) -> int:
        return self._plant.state_dim

    def _reference(self) -> np.ndarray:
        return np.zeros(self._plant.state_dim, dtype=F64)

    def _observe(self) -> np.ndarray:
        return self._plant.measure()

    def _cost(self, x: np.ndarray, u: np.ndarray) -> float:
        e = x - self._reference()
        du = u - self._u_ref
        return float(e @ self._q @ e + du @ self._r @ du)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        if "initial_state" in options:
            x0 = np.asarray(options["initial_state"], dtype=F64)
        elif "trial" in options:
            x0 = Trial(int(options["trial"])).initial_state(self._initial_states)
        else:
            lo, hi = self._initial_states.lower, self._initial_states.upper
            x0 = self.np_random.uniform(lo, hi).astype(F64)
        if seed is not None:
            self._plant.reseed_noise(seed)
        self._plant.reset(x0)
        self._last_obs = self._observe()
        return self._last_obs.copy(), {"state": self._plant.state, "time": self._plant.time}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        u = np.asarray(action, dtype=F64).reshape(self._u_low.shape)
        applied = np.clip(u, self._u_low, self._u_high)
        x = self._plant.state
        reward = -self._cost(x, applied)
        outcome = self._plant.step(u)
        terminated = not outcome.running
        if not terminated:
            self._last_obs = self._observe()
        info = {"state": self._plant.state, "time": self._plant.time, "saturated": outcome.saturated}
        if terminated:
            info["status"] = outcome.status
        return self._last_obs.copy(), reward, terminated, False, info


def _settings(box: tuple[list[float], list[float]], noise_std: Any, substeps: int, control_rate: float) -> PlantSettings:
    noise = [] if noise_std is None else list(np.broadcast_to(np.asarray(noise_std, dtype=F64), (len(box[0]),)))
    return PlantSettings(
        control_rate=control_rate, substeps=substeps, noise_std=noise, state_lower=box[0], state_upper=box[1]
    )


class CartPoleEnv(_PlantEnv):
    """Cart-pole stabilization (experiment 2); parameters default to the paper's true system.

    Arguments:
        cart_mass: Cart mass (kg). Default 1.0.
        pole_mass: Pole mass (kg). Default 0.1.
        half_length: Pivot to the pole's centre of mass (m). Default 0.5.
        gravity: Gravitational acceleration (m/s^2). Default 9.81.
        force_limit: Largest force magnitude (N), the action space's bound. Default 10.
        noise_std: Measurement noise standard deviation, one value or one per state
            component, in the state's units. Default none.
        substeps: Physics steps per control period. Default 5.
        control_rate: Control steps per second (Hz). Default 50.
        analytic: Integrate the paper's equations instead of simulating with rapier. Default
            False.

    Raises:
        ConfigurationError: If a parameter or setting is out of its range.
        BadInputError: If ``noise_std`` has the wrong length.
    """

    def __init__(
        self,
        cart_mass: float = 1.0,
        pole_mass: float = 0.1,
        half_length: float = 0.5,
        gravity: float = 9.81,
        force_limit: float = 10.0,
        noise_std: Any = None,
        substeps: int = 5,
        control_rate: float = 50.0,
        analytic: bool = False,
    ) -> None:
        settings = _settings(_CARTPOLE_BOX, noise_std, substeps, control_rate)
        params = CartPoleParams(cart_mass=cart_mass, pole_mass=pole_mass, half_length=half_length, gravity=gravity)
        if analytic:
            plant = Plant.analytic_cartpole(params=params, force_limit=force_limit, settings=settings)
        else:
            plant = Plant.rapier_cartpole(params=params, force_limit=force_limit, settings=settings)
        ocp = Ocp.paper_cartpole()
        super().__init__(
            plant, InitialStateDistribution.cartpole_stabilization(), _CARTPOLE_BOX, ocp.state_weight, ocp.input_weight, np.zeros(1)
        )


class QuadrotorEnv(_PlantEnv):
    """2D quadrotor stabilization at ``[0, 0, 1, 0, 0, 0]`` (experiment 3); parameters default
    to the paper's true system.

    Arguments:
        mass: Mass (kg). Default 0.027.
        inertia: Pitch moment of inertia (kg m^2). Default 1.4e-5.
        arm_length: Rotor-to-rotor distance (m). Default 0.0397.
        gravity: Gravitational acceleration (m/s^2). Default 9.81.
        thrust_min: Lower thrust bound per rotor (N), the action space's. Default 0.05632.
        thrust_max: Upper thrust bound per rotor (N). Default 0.29668.
        noise_std: Measurement noise standard deviation, one value or one per state
            component, in the state's units. Default none.
        substeps: Physics steps per control period. Default 5.
        control_rate: Control steps per second (Hz). Default 50.
        analytic: Integrate the equations instead of simulating with rapier. Default False.

    Raises:
        ConfigurationError: If a parameter or setting is out of its range.
        BadInputError: If ``noise_std`` has the wrong length.
    """

    def __init__(
        self,
        mass: float = 0.027,
        inertia: float = 1.4e-5,
        arm_length: float = 0.0397,
        gravity: float = 9.81,
        thrust_min: float = 0.05632,
        thrust_max: float = 0.29668,
        noise_std: Any = None,
        substeps: int = 5,
        control_rate: float = 50.0,
        analytic: bool = False,
    ) -> None:
        settings = _settings(_QUADROTOR_BOX, noise_std, substeps, control_rate)
        params = QuadrotorParams(
            mass=mass, inertia=inertia, arm_length=arm_length, gravity=gravity, thrust_min=thrust_min, thrust_max=thrust_max
        )
        if analytic:
            plant = Plant.analytic_quadrotor(params=params, settings=settings)
        else:
            plant = Plant.rapier_quadrotor(params=params, settings=settings)
        ocp = Ocp.paper_quadrotor()
        hover = np.full(2, mass * gravity / 2.0)
        super().__init__(plant, self._distribution(), _QUADROTOR_BOX, ocp.state_weight, ocp.input_weight, hover)

    def _distribution(self) -> InitialStateDistribution:
        return InitialStateDistribution.quadrotor_stabilization()

    def _reference(self) -> np.ndarray:
        return np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


class QuadrotorTrackEnv(QuadrotorEnv):
    """2D quadrotor following the circle of centre (0, 1), radius 0.5 m, period 15 s
    (experiment 4); the observation is the measured state followed by the reference."""

    def _distribution(self) -> InitialStateDistribution:
        return InitialStateDistribution.quadrotor_tracking()

    def _observation_width(self) -> int:
        return 12

    def _reference(self) -> np.ndarray:
        return circle_reference(self._plant.time)

    def _observe(self) -> np.ndarray:
        return np.concatenate([self._plant.measure(), self._reference()])


class VanDerPolEnv(_PlantEnv):
    """The Van der Pol oscillator with an input on its acceleration, driven to the origin.

    Arguments:
        mu: Damping parameter. Default 0.3.
        force_limit: Largest input magnitude, the action space's bound. Default 1.
        noise_std: Measurement noise standard deviation, one value or one per state
            component, in the state's units. Default none.
        substeps: Physics steps per control period. Default 5.
        control_rate: Control steps per second (Hz). Default 50.

    Raises:
        ConfigurationError: If a parameter or setting is out of its range.
        BadInputError: If ``noise_std`` has the wrong length.
    """

    def __init__(
        self,
        mu: float = 0.3,
        force_limit: float = 1.0,
        noise_std: Any = None,
        substeps: int = 5,
        control_rate: float = 50.0,
    ) -> None:
        settings = _settings(_VDP_BOX, noise_std, substeps, control_rate)
        model = Dynamics.van_der_pol(mu=mu, with_input=True)
        plant = Plant.from_dynamics(model, [-force_limit], [force_limit], settings=settings)
        super().__init__(
            plant, InitialStateDistribution.van_der_pol_training(), _VDP_BOX, np.eye(2), np.array([[0.1]]), np.zeros(1)
        )


ENVIRONMENTS = {
    "metampc/CartPole-v0": ("metampc.envs:CartPoleEnv", 500),
    "metampc/Quadrotor-v0": ("metampc.envs:QuadrotorEnv", 500),
    "metampc/QuadrotorTrack-v0": ("metampc.envs:QuadrotorTrackEnv", 750),
    "metampc/VanDerPol-v0": ("metampc.envs:VanDerPolEnv", 500),
}


def register_envs() -> None:
    """Registers the environments with gymnasium (idempotent)."""
    for env_id, (entry_point, steps) in ENVIRONMENTS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)


register_envs()
