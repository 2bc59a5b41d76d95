"""The paper's cart-pole and planar quadrotor in PyBullet: against our analytic twins, gymnasium's
env checker, and the experiments' backend "pybullet"."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("gymnasium")

import metampc  # noqa: E402
from metampc.plants import SimulatorPlant  # noqa: E402
from metampc.plants import pybullet as pb  # noqa: E402

G = 9.8


def semi_implicit_euler(f, x, u, dt):
    """Bullet's multibody step: velocities from the accelerations at the start, then positions
    from the new velocities (states ordered position, velocity per joint)."""
    a = f(x, u)
    x = x.copy()
    x[1::2] += dt * a[1::2]
    x[0::2] += dt * x[1::2]
    return x


def cartpole_inputs(k):
    return np.array([6.0 * np.sin(0.9 * k)])


def quadrotor_inputs(k):
    return np.array([0.13 + 0.02 * np.sin(0.8 * k), 0.135 - 0.015 * np.cos(0.5 * k)])


CASES = [
    ("cartpole", np.array([0.1, 0.2, 0.15, -0.3]), cartpole_inputs, lambda: metampc.Dynamics.cartpole(metampc.CartPoleParams(gravity=G))),
    ("quadrotor", np.array([0.1, 0.2, 1.0, -0.1, 0.1, 0.3]), quadrotor_inputs, lambda: metampc.Dynamics.quadrotor(metampc.QuadrotorParams(gravity=G))),
]


@pytest.mark.parametrize("system,x0,inputs,model", CASES, ids=[c[0] for c in CASES])
def test_pybullet_is_our_model_integrated_by_semi_implicit_euler(system, x0, inputs, model):
    f = model()
    for substeps in (1, 4):
        plant = pb.paper_plant(0, system=system, control_period=0.02, substeps=substeps, gravity=G)
        assert isinstance(plant, SimulatorPlant)
        plant.reset(x0)
        x = x0.copy()
        for k in range(25):  # 0.5 s
            u = inputs(k)
            plant.step(u)
            for _ in range(substeps):
                x = semi_implicit_euler(lambda s, v: np.asarray(f(s, v)), x, u, 0.02 / substeps)
        np.testing.assert_allclose(plant.measure(), x, atol=1e-10, rtol=1e-10)
        plant.close()


@pytest.mark.parametrize("system,x0,inputs,model", CASES, ids=[c[0] for c in CASES])
def test_pybullet_and_our_rk4_twin_differ_by_the_first_order_integrator(system, x0, inputs, model):
    """Against our analytic plant (RK4 at the physics rate): the gap is Euler's, first order in
    the step, so four times the substeps leave about a quarter of it."""
    gaps = []
    for substeps in (1, 4):
        settings = metampc.PlantSettings(substeps=substeps)
        if system == "cartpole":
            twin = metampc.Plant.analytic_cartpole(params=metampc.CartPoleParams(gravity=G), settings=settings)
        else:
            twin = metampc.Plant.analytic_quadrotor(params=metampc.QuadrotorParams(gravity=G), settings=settings)
        plant = pb.paper_plant(0, system=system, substeps=substeps, gravity=G)
        plant.reset(x0)
        twin.reset(x0)
        for k in range(10):  # 0.2 s
            plant.step(inputs(k))
            twin.step(inputs(k))
        gaps.append(np.abs(plant.measure() - twin.state).max())
        plant.close()
    assert 0 < gaps[0] < 0.1
    assert 2.5 < gaps[0] / gaps[1] < 6.0


def test_the_environments_pass_gymnasiums_env_checker():
    from gymnasium.utils.env_checker import check_env

    for env in (pb.PyBulletCartPoleEnv(), pb.PyBulletQuadrotorEnv(substeps=2)):
        check_env(env, skip_render_check=True)
        obs, _ = env.reset(seed=3, options={"initial_state": env._default_state()})
        assert env.observation_space.contains(obs)
        env.close()


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="substeps"):
        pb.PyBulletCartPoleEnv(substeps=0)
    with pytest.raises(ValueError, match="gravity"):
        pb.PyBulletQuadrotorEnv(gravity=float("nan"))
    with pytest.raises(ValueError, match="system"):
        pb.paper_plant(0, system="vanderpol")


def test_the_pybullet_backend_runs_the_paper_experiments():
    """`{"plant": "pybullet"}` reaches the backend from the experiment functions; the nominal
    MPC's first second on it follows the same trial on rapier (the same system, two engines)."""
    cart_init = metampc.Mlp([5, 64, 64, 64, 2], seed=0)
    nominal_only = [{"variant": "nominal", "every_step": False}]
    config = {"trials": 1, "duration": 1.0, "controllers": nominal_only}
    on_bullet = metampc.run_cartpole(cart_init, {**config, "plant": "pybullet"})
    on_rapier = metampc.run_cartpole(cart_init, config)
    assert on_bullet["config"]["plant"] == "pybullet"
    bullet, rapier = (np.array(r["controllers"][0]["example_states"]) for r in (on_bullet, on_rapier))
    assert bullet.shape == rapier.shape == (51, 4)
    np.testing.assert_allclose(bullet[0], rapier[0])
    assert 0 < np.abs(bullet - rapier).max() < 0.05
    quad_init = metampc.Mlp([8, 64, 64, 64, 3], seed=0)
    q = metampc.run_quadrotor(
        metampc.QuadrotorTask.STABILIZE,
        quad_init,
        {"trials": 1, "duration": 2.0, "controllers": nominal_only, "plant": "pybullet", "physics_substeps": 1, "gravity": 9.8},
    )
    (quad,) = q["controllers"]
    assert quad["crashes"] == 0 and quad["trials"][0]["late_error"] < quad["trials"][0]["early_error"]


def test_a_factory_and_a_named_backend_are_refused_together():
    init = metampc.Mlp([5, 64, 64, 64, 2], seed=0)
    with pytest.raises(metampc.ConfigurationError, match="plant"):
        metampc.run_cartpole(init, {"trials": 1, "plant": "pybullet"}, plant=pb.paper_plant)
    with pytest.raises(metampc.ConfigurationError, match="unknown plant backend"):
        metampc.run_cartpole(init, {"trials": 1, "plant": "gazebo"})


def test_the_ablation_row_plant_pybullet_runs_by_name():
    import tempfile

    from test_ablations import TINY

    with tempfile.TemporaryDirectory() as cache:
        r = metampc.run_ablations(TINY, cache, factors=["plant: PyBullet"])
    rows = [(row["factor"], row["experiment"]) for row in r["rows"]]
    assert rows == [
        ("plant: PyBullet", "cartpole"),
        ("plant: PyBullet", "quadrotor_stabilization"),
        ("plant: PyBullet", "quadrotor_tracking"),
    ]
    assert "plant: PyBullet" in r["table"] and "PyBullet" in dict(r["factors"])["plant: PyBullet"]
    for row in r["rows"]:
        assert [c["controller"] for c in row["cells"]] == ["nominal", "mlp", "meta_mlp"]
