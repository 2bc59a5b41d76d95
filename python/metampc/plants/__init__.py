"""Plants from users' simulators: MuJoCo, PyBullet, any gymnasium environment, any object.

The experiment functions (``run_cartpole``, ``run_quadrotor``) take a ``plant=`` factory in
place of our rapier plants, and ``Plant.from_simulator`` wraps one simulator as a metampc
``Plant``. A simulator follows the :class:`SimulatorPlant` protocol::

    class MySimulator:
        control_period = 0.02            # seconds one step() covers
        def reset(self, x0): ...         # put the system in state x0 (our coordinates)
        def step(self, u): ...           # hold input u for one control period
        def measure(self): ...           # the true state, a float array of the state dimension

    def factory(seed, *, system, experiment, control_period, substeps, gravity):
        return MySimulator(...)          # one per trial, seeded by the trial

    metampc.run_cartpole(init, {"trials": 10}, plant=factory)

metampc does the rest as on its own plants, so that a setting means the same on every backend:
the input is saturated to the MPC problem's limits, ``measure()`` gets the experiment's seeded
noise, and a NaN state (or one outside the episode box) ends the trial with a status. An
exception in the simulator stops the run with a ``SolverError`` that holds its traceback; a
state of the wrong length is a ``BadInputError``.

A gymnasium environment becomes a simulator through a state accessor (:class:`GymPlant`):
``get_state(env)`` and ``set_state(env, x)`` map between the environment's internal state and
ours, ``action(u)`` maps our input to its action. The backends here:

- :func:`metampc.plants.mujoco.inverted_pendulum`: gymnasium's ``InvertedPendulum-v5``
  (MuJoCo), in our cart-pole convention, with a nominal guess read from its model;
- :mod:`metampc.plants.pybullet`: the paper's cart-pole and planar quadrotor in PyBullet (the
  authors' simulator), from URDFs in ``metampc/assets``, as gymnasium environments; they are
  the plant backend ``"pybullet"`` of the experiments (``{"plant": "pybullet"}``).

Install the simulators with ``pip install metampc[sim]``.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = ["GymPlant", "SimulatorPlant"]


@runtime_checkable
class SimulatorPlant(Protocol):
    """What a simulator offers metampc (see the module docs)."""

    control_period: float

    def reset(self, x0: NDArray[np.float64]) -> None:
        """Puts the simulator in state ``x0``."""

    def step(self, u: NDArray[np.float64]) -> None:
        """Holds ``u`` for one control period."""

    def measure(self) -> NDArray[np.float64]:
        """The true state."""


class GymPlant:
    """A gymnasium environment as a :class:`SimulatorPlant`, through a state accessor.

    Args:
        env: The environment (``gym.make(...)`` or an instance).
        get_state: ``get_state(env) -> x``, the state in the controller's coordinates.
        set_state: ``set_state(env, x)``, called after ``env.reset(seed=seed)``.
        action: ``action(u) -> a``, our input as the environment's action. Default identity.
        control_period: Seconds one ``env.step`` covers. Default ``env.unwrapped.dt``.
        seed: Seed of ``env.reset``. Default 0.

    The environment's own termination is not used: the episode box is the experiment's.
    """

    def __init__(
        self,
        env: Any,
        *,
        get_state: Callable[[Any], Any],
        set_state: Callable[[Any, NDArray[np.float64]], None],
        action: Callable[[NDArray[np.float64]], Any] | None = None,
        control_period: float | None = None,
        seed: int = 0,
    ) -> None:
        self.env = env
        self._get_state = get_state
        self._set_state = set_state
        self._action = action if action is not None else (lambda u: u)
        self.control_period = float(control_period if control_period is not None else env.unwrapped.dt)
        self._seed = seed

    def reset(self, x0: NDArray[np.float64]) -> None:
        self.env.reset(seed=self._seed)
        self._set_state(self.env, np.asarray(x0, dtype=np.float64))

    def step(self, u: NDArray[np.float64]) -> None:
        action = np.asarray(self._action(np.asarray(u, dtype=np.float64)), dtype=self.env.action_space.dtype)
        self.env.step(action)

    def measure(self) -> NDArray[np.float64]:
        return np.asarray(self._get_state(self.env), dtype=np.float64)

    def close(self) -> None:
        """Closes the environment."""
        self.env.close()
