"""gymnasium's ``InvertedPendulum-v5`` (MuJoCo) as a cart-pole plant in our convention.

gymnasium's cart-pole shares none of our parameters. Its model (``env.unwrapped.model``, the
XML ``inverted_pendulum.xml``): a capsule cart on a slider limited to [-1, 1] m, a capsule pole
0.6 m long on a hinge limited to +-90 deg, masses from the geometry at density 1000 (about
10.5 kg and 5.0 kg), damping 1 on both joints, RK4 at 0.02 s with 2 frames per step, and a
motor of gear 100 on the slider whose action in [-3, 3] is a force of ``100 a`` N.

The conventions match ours once read: ``qpos = [slider, hinge]``, ``qvel`` likewise; the hinge
turns about +y, so a positive angle tilts the pole towards +x and grows under gravity, as our
``th``. The state is ``[qpos[0], qvel[0], qpos[1], qvel[1]]`` and our force ``F`` is the action
``F / gear``.

:func:`inverted_pendulum` builds the plant at our control period (``frame_skip = substeps``,
the MuJoCo timestep ``control_period / substeps``) and gravity; :func:`nominal_guess` is the
nominal model a user reads off the model (docs/decisions.md says what it leaves out).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from metampc.plants import GymPlant

ENV_ID = "InvertedPendulum-v5"

#: Initial states of the trials, ``[lower, upper]``: ours (docs/protocol.md) with the cart
#: within +-0.5 m, because gymnasium's slider ends at +-1 m (ours allow +-2 m).
INITIAL_STATES = [[-0.5, -0.1, -0.2, -0.1], [0.5, 0.1, 0.2, 0.1]]


def _state(env: Any) -> np.ndarray:
    data = env.unwrapped.data
    return np.array([data.qpos[0], data.qvel[0], data.qpos[1], data.qvel[1]], dtype=np.float64)


def _set_state(env: Any, x: np.ndarray) -> None:
    env.unwrapped.set_state(np.array([x[0], x[2]]), np.array([x[1], x[3]]))


def make_env(*, control_period: float = 0.02, substeps: int = 1, gravity: float | None = None) -> Any:
    """``InvertedPendulum-v5`` stepping ``control_period`` per ``step`` in ``substeps`` MuJoCo
    steps, with gravity ``gravity`` (m/s^2; none: the model's 9.81)."""
    if not (isinstance(substeps, int) and 1 <= substeps <= 1000):
        raise ValueError(f"substeps: expected an integer in [1, 1000], got {substeps}")
    if not (np.isfinite(control_period) and control_period > 0):
        raise ValueError(f"control_period: expected a positive number, got {control_period}")
    env = gym.make(ENV_ID, frame_skip=substeps)
    unwrapped: Any = env.unwrapped  # gymnasium types it as Env, which has no `model`
    model = unwrapped.model
    model.opt.timestep = control_period / substeps
    if gravity is not None:
        model.opt.gravity[:] = [0.0, 0.0, -float(gravity)]
    return env


def gear(env: Any) -> float:
    """Newtons per unit of action of the slider's motor."""
    return float(env.unwrapped.model.actuator_gear[0, 0])


def force_limit(env: Any) -> float:
    """The largest force the motor can apply (N): ``gear * max |action|``."""
    return gear(env) * float(np.max(np.abs(env.unwrapped.model.actuator_ctrlrange[0])))


def nominal_guess(env: Any) -> dict[str, float]:
    """Our cart-pole parameters as a user reads them off ``env.unwrapped.model``: the cart's and
    the pole's masses (``body_mass``) and the pole's centre of mass above the hinge
    (``body_ipos``) as the half length. What our equations cannot hold (joint damping, the
    capsule's inertia beyond a thin rod's, the joint limits) stays for the network."""
    model = env.unwrapped.model
    cart, pole = model.body("cart").id, model.body("pole").id
    return {
        "cart_mass": float(model.body_mass[cart]),
        "pole_mass": float(model.body_mass[pole]),
        "half_length": float(model.body_ipos[pole][2]),
    }


def paper_like_ocp(force_limit: float) -> Any:
    """The paper's cart-pole MPC problem (20 intervals of 0.05 s, ``Q = diag(5, 0.1, 5, 0.1)``)
    for a motor of ``force_limit`` newtons: the input bounded by it, and the input weight
    ``R = 0.1 (10 / force_limit)^2`` so that a full-scale force costs what the paper's 10 N
    does."""
    from metampc import Ocp

    r = 0.1 * (10.0 / force_limit) ** 2
    return Ocp(
        4,
        1,
        np.array([5.0, 0.1, 5.0, 0.1]),
        np.array([r]),
        horizon=20,
        dt=0.05,
        input_lower=np.array([-force_limit]),
        input_upper=np.array([force_limit]),
    )


def inverted_pendulum(
    seed: int = 0,
    *,
    control_period: float = 0.02,
    substeps: int = 1,
    gravity: float | None = None,
    **_: Any,
) -> GymPlant:
    """The plant factory: ``InvertedPendulum-v5`` as a :class:`~metampc.plants.SimulatorPlant`
    in our cart-pole convention (takes and ignores the other keywords of the experiments'
    factory call)."""
    env = make_env(control_period=control_period, substeps=substeps, gravity=gravity)
    g = gear(env)
    return GymPlant(
        env,
        get_state=_state,
        set_state=_set_state,
        action=lambda u: u / g,
        control_period=control_period,
        seed=seed,
    )
