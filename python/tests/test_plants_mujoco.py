"""gymnasium's InvertedPendulum-v5 (MuJoCo) as a cart-pole plant: our conventions, against an
analytic twin, gymnasium's env checker, and the adaptive MPC's closed loop on it."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")
gym = pytest.importorskip("gymnasium")

import metampc  # noqa: E402
from metampc.plants import SimulatorPlant  # noqa: E402
from metampc.plants import mujoco as mj  # noqa: E402


def lagrangian_cartpole(model, gravity=9.81):
    """The cart-pole of `model` from its own numbers: the pole's inertia about its centre, its
    centre of mass (slightly off the hinge's vertical: the capsule runs to (0.001, 0.6)), the
    damping of both joints; `xdot(x, F)`."""
    cart, pole = model.body("cart").id, model.body("pole").id
    mc, mp = model.body_mass[cart], model.body_mass[pole]
    ix, _, iz = model.body_ipos[pole]
    l, phi = np.hypot(ix, iz), np.arctan2(ix, iz)
    inertia = model.body_inertia[pole][1]
    b_cart, b_pole = model.dof_damping

    def f(x, force):
        _, pd, th, thd = x
        s, c = np.sin(th + phi), np.cos(th + phi)
        mass = np.array([[mc + mp, mp * l * c], [mp * l * c, inertia + mp * l * l]])
        rhs = np.array([force - b_cart * pd + mp * l * thd * thd * s, mp * gravity * l * s - b_pole * thd])
        pdd, thdd = np.linalg.solve(mass, rhs)
        return np.array([pd, pdd, thd, thdd])

    return f


def rk4(f, x, u, dt):
    k1 = f(x, u)
    k2 = f(x + dt / 2 * k1, u)
    k3 = f(x + dt / 2 * k2, u)
    k4 = f(x + dt * k3, u)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def forces(k):
    return 40.0 * np.sin(0.7 * k)


def test_the_adapter_speaks_our_convention_and_matches_the_models_own_twin():
    plant = mj.inverted_pendulum(0, control_period=0.02, substeps=1)
    assert isinstance(plant, SimulatorPlant)
    model = plant.env.unwrapped.model
    assert model.opt.timestep == pytest.approx(0.02) and plant.env.unwrapped.frame_skip == 1
    f = lagrangian_cartpole(model)
    x0 = np.array([0.1, 0.2, 0.1, -0.3])
    plant.reset(x0)
    np.testing.assert_allclose(plant.measure(), x0, atol=1e-12)
    x = x0.copy()
    for k in range(15):  # 0.3 s, away from the joint limits
        plant.step(np.array([forces(k)]))
        x = rk4(f, x, forces(k), 0.02)
        # MuJoCo's RK4 on the same equations: 1.3e-8 apart after 0.3 s (our equations give
        # 1e-2 with the guessed parameters).
        np.testing.assert_allclose(plant.measure(), x, atol=1e-7, rtol=0)
    # A positive angle falls further (our sign), a positive force pushes the cart to +p and the
    # pole back (gear 100 applied).
    plant.reset(np.array([0.0, 0.0, 0.05, 0.0]))
    plant.step(np.array([0.0]))
    assert plant.measure()[3] > 0
    plant.reset(np.zeros(4))
    plant.step(np.array([50.0]))
    x1 = plant.measure()
    assert x1[1] > 0 and x1[3] < 0
    plant.close()


def test_our_equations_with_the_guessed_parameters_differ_by_what_they_leave_out():
    plant = mj.inverted_pendulum(0)
    model = plant.env.unwrapped.model
    guess = mj.nominal_guess(plant.env)
    assert guess["cart_mass"] == pytest.approx(10.472, abs=1e-3) and guess["pole_mass"] == pytest.approx(5.019, abs=1e-3)
    assert guess["half_length"] == pytest.approx(0.3, abs=1e-3)
    ours = metampc.Dynamics.cartpole(metampc.CartPoleParams(**guess, gravity=9.81))
    x0 = np.array([0.1, 0.2, 0.1, -0.3])

    def gap_after(steps):
        plant.reset(x0)
        x = x0.copy()
        for k in range(steps):
            plant.step(np.array([forces(k)]))
            x = ours.rk4_step(x, np.array([forces(k)]), 0.02)[0]
        return np.abs(plant.measure() - x).max()

    with_damping = gap_after(10)
    model.dof_damping[:] = 0.0
    without = gap_after(10)
    # The joint damping is most of the gap; the capsule's inertia (6 % above a thin rod's about
    # the hinge) and its 1.7 mrad tilt the rest.
    assert without < 0.3 * with_damping
    assert 1e-4 < without < 0.03
    plant.close()


def test_gymnasium_env_checker_passes_on_the_environment_we_drive():
    from gymnasium.utils.env_checker import check_env

    env = mj.make_env(control_period=0.02, substeps=2)
    assert env.unwrapped.dt == pytest.approx(0.02)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_the_nominal_mpc_with_the_guessed_model_stabilizes_the_mujoco_pendulum():
    env = mj.make_env()
    guess, limit = mj.nominal_guess(env), mj.force_limit(env)
    env.close()
    ocp = mj.paper_like_ocp(limit)
    init = metampc.Mlp([5, 64, 64, 64, 2], seed=0)
    config = {
        "trials": 2,
        "duration": 3.0,
        "controllers": [{"variant": "nominal", "every_step": False}],
        "protocol": {"initial_states": mj.INITIAL_STATES},
    }
    r = metampc.run_cartpole(init, config, plant=mj.inverted_pendulum, nominal=guess, ocp=ocp)
    (nominal,) = r["controllers"]
    assert nominal["crashes"] == 0
    assert nominal["success_rate"] == 1.0
