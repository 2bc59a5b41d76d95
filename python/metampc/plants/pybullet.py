"""The paper's cart-pole and planar quadrotor in PyBullet, the authors' simulator.

The bodies come from URDFs written from the paper's parameters (``metampc/assets``; the
numbers of docs/protocol.md, systems): the cart-pole's 1.0 kg cart and uniform 0.1 kg pole of
half length 0.5 m, the quadrotor's 0.027 kg body with I_yy = 1.4e-5 kg m^2 and its rotors at
L / sqrt(2) (the X-configuration arm). Each environment has its own PyBullet client (``DIRECT``,
no GUI), no collision shapes, no joint motors and no link damping (PyBullet's defaults add a
velocity motor per joint and 0.04 damping per link; both are switched off), so the dynamics are
the multibody's alone. PyBullet's multibody integrator is semi-implicit Euler: velocities from
the accelerations at the step's start, positions from the new velocities.

The authors stepped PyBullet at the control rate, 50 Hz, with g = 9.8 (safe-control-gym);
``substeps`` and ``gravity`` choose (the ablation row "plant: PyBullet" keeps ours, 5 substeps
and 9.81, to change one factor; ``substeps=1, gravity=9.8`` is the authors').

The environments follow gymnasium (observation: the state; action: the input; reward: the
negative stage cost of the paper's MPC; terminated when the state leaves the experiment's
episode box) and offer ``state()`` / ``set_state(x)``; :func:`paper_plant` is the plant factory
of the experiments' backend ``"pybullet"``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import pybullet  # type: ignore[import-not-found]  # pybullet ships no stubs
from gymnasium import spaces
from pybullet_utils.bullet_client import BulletClient  # type: ignore[import-untyped]

from metampc.plants import GymPlant

F64 = np.float64
_CARTPOLE_BOX = (np.array([-10.0, -50.0, -100.0, -100.0]), np.array([10.0, 50.0, 100.0, 100.0]))
_QUADROTOR_BOX = (
    np.array([-20.0, -50.0, -20.0, -50.0, -50.0, -500.0]),
    np.array([20.0, 50.0, 20.0, 50.0, 50.0, 500.0]),
)
#: The paper's thrust limits per rotor (N).
THRUST_LIMITS = (0.05632, 0.29668)


def urdf_path(name: str) -> str:
    """The path of the packaged URDF ``name`` (``"cartpole.urdf"``, ``"quadrotor_2d.urdf"``)."""
    return str(Path(__file__).resolve().parent.parent / "assets" / name)


class _BulletEnv(gym.Env[np.ndarray, np.ndarray]):
    """One PyBullet client, one URDF, its joints as the state (subclasses say which)."""

    metadata: dict[str, Any] = {"render_modes": []}
    _urdf = ""
    _joints: tuple[str, ...] = ()
    _box: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))
    _q = np.zeros(0)
    _r = np.zeros(0)
    _u_ref = np.zeros(0)

    def __init__(self, *, control_period: float = 0.02, substeps: int = 1, gravity: float = 9.8) -> None:
        if not (np.isfinite(control_period) and control_period > 0):
            raise ValueError(f"control_period: expected a positive number, got {control_period}")
        if not (isinstance(substeps, int) and 1 <= substeps <= 1000):
            raise ValueError(f"substeps: expected an integer in [1, 1000], got {substeps}")
        if not (np.isfinite(gravity) and gravity >= 0):
            raise ValueError(f"gravity: expected a finite number >= 0, got {gravity}")
        self.dt = float(control_period)
        self.substeps = substeps
        self.gravity = float(gravity)
        self._client: BulletClient | None = BulletClient(connection_mode=pybullet.DIRECT)
        c = self._client
        c.setGravity(0.0, 0.0, -self.gravity)
        c.setTimeStep(self.dt / substeps)
        # The URDF's inertias, not ones PyBullet would derive from (absent) collision shapes.
        self._body = c.loadURDF(urdf_path(self._urdf), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        names = [c.getJointInfo(self._body, j)[1].decode() for j in range(c.getNumJoints(self._body))]
        self._index = {n: i for i, n in enumerate(names)}
        self._moving = [self._index[n] for n in self._joints]
        for j in range(-1, c.getNumJoints(self._body)):
            c.changeDynamics(self._body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
        c.setJointMotorControlArray(
            self._body, self._moving, pybullet.VELOCITY_CONTROL, forces=[0.0] * len(self._moving)
        )
        low, high = self._box
        self.observation_space = spaces.Box(low=low, high=high, dtype=F64)
        self._x = np.zeros(len(self._joints) * 2)

    # -- state ------------------------------------------------------------------------------
    def state(self) -> np.ndarray:
        """The state ``[q_0, q_0', q_1, q_1', ...]`` of the moving joints."""
        c = self._require()
        states = c.getJointStates(self._body, self._moving)
        return np.array([v for s in states for v in (s[0], s[1])], dtype=F64)

    def set_state(self, x: np.ndarray) -> None:
        """Puts the joints at ``x`` (positions and velocities)."""
        c = self._require()
        x = np.asarray(x, dtype=F64)
        if x.shape != (2 * len(self._moving),):
            raise ValueError(f"x: expected shape ({2 * len(self._moving)},), got {x.shape}")
        for k, j in enumerate(self._moving):
            c.resetJointState(self._body, j, targetValue=float(x[2 * k]), targetVelocity=float(x[2 * k + 1]))

    def _require(self) -> BulletClient:
        if self._client is None:
            raise RuntimeError("the environment is closed")
        return self._client

    def _apply(self, u: np.ndarray) -> None:  # pragma: no cover - the subclasses'
        raise NotImplementedError

    # -- gymnasium --------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts from ``options["initial_state"]``, else from a small random state."""
        super().reset(seed=seed)
        if options and "initial_state" in options:
            x0 = np.asarray(options["initial_state"], dtype=F64)
        else:
            x0 = self._default_state() + self.np_random.uniform(-0.05, 0.05, size=self._x.shape)
        self.set_state(x0)
        return self.state(), {}

    def _default_state(self) -> np.ndarray:
        return np.zeros(self._x.shape)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Holds the action for one control period (``substeps`` physics steps)."""
        c = self._require()
        box = self.action_space
        assert isinstance(box, spaces.Box)
        u = np.clip(np.asarray(action, dtype=F64).reshape(box.shape), box.low, box.high)
        for _ in range(self.substeps):
            self._apply(u)
            c.stepSimulation()
        x = self.state()
        e, du = x - self._reference(), u - self._u_ref
        reward = -float(e @ (self._q * e) + du @ (self._r * du))
        low, high = self._box
        terminated = bool(not np.all(np.isfinite(x)) or np.any(x < low) or np.any(x > high))
        obs = np.clip(np.nan_to_num(x), low, high)
        return obs, reward, terminated, False, {}

    def _reference(self) -> np.ndarray:
        return np.zeros(self._x.shape)

    def close(self) -> None:
        client = getattr(self, "_client", None)
        if client is not None:
            try:
                client.disconnect()
            except pybullet.error:  # already gone
                pass
            self._client = None

    def __del__(self) -> None:
        self.close()


class PyBulletCartPoleEnv(_BulletEnv):
    """The paper's cart-pole in PyBullet: state ``[p, p', th, th']`` (th = 0 upright, positive
    towards +x), action the force on the cart in [-10, 10] N."""

    _urdf = "cartpole.urdf"
    _joints = ("slider", "hinge")
    _box = _CARTPOLE_BOX
    _q = np.array([5.0, 0.1, 5.0, 0.1])
    _r = np.array([0.1])
    _u_ref = np.zeros(1)

    def __init__(self, *, control_period: float = 0.02, substeps: int = 1, gravity: float = 9.8) -> None:
        super().__init__(control_period=control_period, substeps=substeps, gravity=gravity)
        self.action_space = spaces.Box(low=-10.0, high=10.0, shape=(1,), dtype=F64)

    def _apply(self, u: np.ndarray) -> None:
        c = self._require()
        c.setJointMotorControl2(self._body, self._moving[0], pybullet.TORQUE_CONTROL, force=float(u[0]))


class PyBulletQuadrotorEnv(_BulletEnv):
    """The paper's planar quadrotor in PyBullet: state ``[x, x', z, z', th, th']``, action the
    two rotor thrusts in [0.05632, 0.29668] N (rotor 1 at +d, rotor 2 at -d along the body's x
    axis), holding ``[0, 0, 1, 0, 0, 0]``."""

    _urdf = "quadrotor_2d.urdf"
    _joints = ("x", "z", "pitch")
    _box = _QUADROTOR_BOX
    _q = np.array([5.0, 0.1, 5.0, 0.1, 0.1, 0.1])
    _r = np.array([0.1, 0.1])

    def __init__(self, *, control_period: float = 0.02, substeps: int = 1, gravity: float = 9.8) -> None:
        super().__init__(control_period=control_period, substeps=substeps, gravity=gravity)
        self._u_ref = np.full(2, 0.5 * 0.027 * self.gravity)
        self.action_space = spaces.Box(low=THRUST_LIMITS[0], high=THRUST_LIMITS[1], shape=(2,), dtype=F64)
        self._rotors = [self._index["arm_1"], self._index["arm_2"]]

    def _apply(self, u: np.ndarray) -> None:
        # External forces last one simulation step: applied again before every substep.
        c = self._require()
        # The link frames of the last step are stale until forward kinematics run again.
        c.getLinkState(self._body, self._rotors[0], computeForwardKinematics=True)
        for link, thrust in zip(self._rotors, u):
            c.applyExternalForce(self._body, link, [0.0, 0.0, float(thrust)], [0.0, 0.0, 0.0], pybullet.LINK_FRAME)

    def _default_state(self) -> np.ndarray:
        return np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])

    def _reference(self) -> np.ndarray:
        return np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


def _env_plant(env: _BulletEnv, seed: int) -> GymPlant:
    return GymPlant(
        env,
        get_state=lambda e: e.unwrapped.state(),
        set_state=lambda e, x: e.unwrapped.set_state(x),
        control_period=env.dt,
        seed=seed,
    )


def paper_plant(
    seed: int = 0,
    *,
    system: str,
    experiment: str = "",
    control_period: float = 0.02,
    substeps: int = 1,
    gravity: float = 9.8,
) -> GymPlant:
    """The plant factory of the backend ``"pybullet"``: the PyBullet twin of ``system``
    (``"cartpole"`` or ``"quadrotor"``) at the experiment's rate, substeps and gravity."""
    del experiment  # stabilization and tracking fly the same body
    if system == "cartpole":
        env: _BulletEnv = PyBulletCartPoleEnv(control_period=control_period, substeps=substeps, gravity=gravity)
    elif system == "quadrotor":
        env = PyBulletQuadrotorEnv(control_period=control_period, substeps=substeps, gravity=gravity)
    else:
        raise ValueError(f'system: expected "cartpole" or "quadrotor", got {system!r}')
    return _env_plant(env, seed)
