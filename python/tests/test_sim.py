"""Plant bindings: analytic twins against RK4 of the models, rapier against the twins, noise,
episode ends, task families and trials."""

import numpy as np
import pytest

import metampc


def test_analytic_plant_is_rk4_of_the_model_at_the_physics_rate():
    plant = metampc.Plant.analytic_cartpole(settings=metampc.PlantSettings(substeps=5))
    model = metampc.Dynamics.cartpole()
    x = np.array([0.2, 0.0, 0.1, 0.0])
    plant.reset(x)
    for k in range(20):
        u = np.array([np.sin(0.3 * k)])
        plant.step(u)
        for _ in range(5):
            x = model.rk4_step(x, u, 0.02 / 5)[0]
    np.testing.assert_allclose(plant.state, x, rtol=1e-13, atol=1e-13)
    assert plant.time == pytest.approx(20 * 0.02)


@pytest.mark.parametrize(
    "rapier, analytic, x0, u",
    [
        (metampc.Plant.rapier_cartpole, metampc.Plant.analytic_cartpole, [0.0, 0.0, 0.1, 0.0], [0.5]),
        (metampc.Plant.rapier_quadrotor, metampc.Plant.analytic_quadrotor, [0.0, 0.0, 1.0, 0.0, 0.05, 0.0], [0.14, 0.135]),
    ],
)
def test_rapier_plants_follow_their_analytic_twins(rapier, analytic, x0, u):
    settings = metampc.PlantSettings(substeps=20)  # 1 kHz physics
    a, b = rapier(settings=settings), analytic(settings=settings)
    for p in (a, b):
        p.reset(np.array(x0))
    for _ in range(50):  # 1 s
        a.step(np.array(u))
        b.step(np.array(u))
    assert np.max(np.abs(a.state - b.state)) < 1e-2


def test_measurement_noise_is_seeded():
    def measurements(seed):
        plant = metampc.Plant.rapier_cartpole(settings=metampc.PlantSettings(noise_std=[0.01] * 4, noise_seed=seed))
        plant.reset(np.zeros(4))
        return np.stack([plant.measure() for _ in range(100)])

    first, again, other = measurements(3), measurements(3), measurements(4)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    assert 0.007 < first.std() < 0.013


def test_episode_ends_with_a_status_and_further_steps_refuse():
    settings = metampc.PlantSettings(state_lower=[-0.5, -50.0, -50.0, -50.0], state_upper=[0.5, 50.0, 50.0, 50.0])
    plant = metampc.Plant.rapier_cartpole(settings=settings)
    plant.reset(np.array([0.0, 0.0, 0.0, 0.0]))
    outcome = None
    for _ in range(200):
        outcome = plant.step(np.array([10.0]))
        if not outcome.running:
            break
    assert outcome.status == metampc.EpisodeStatus.OUT_OF_BOUNDS and outcome.component == 0
    assert plant.status.status == metampc.EpisodeStatus.OUT_OF_BOUNDS
    with pytest.raises(metampc.MetampcError, match="reset"):
        plant.step(np.array([0.0]))


def test_saturation_and_bad_input():
    plant = metampc.Plant.rapier_cartpole()
    plant.reset(np.zeros(4))
    assert plant.step(np.array([50.0])).saturated
    lo, hi = plant.input_bounds
    np.testing.assert_array_equal(lo, [-10.0])
    np.testing.assert_array_equal(hi, [10.0])
    with pytest.raises(metampc.BadInputError, match="non-finite"):
        plant.step(np.array([np.nan]))
    with pytest.raises(metampc.BadInputError, match=r"u: expected shape \(1,\), got \(2,\)"):
        plant.step(np.zeros(2))
    with pytest.raises(metampc.ConfigurationError):
        metampc.Plant.rapier_cartpole(settings=metampc.PlantSettings(substeps=0))


def test_rollout_and_user_dynamics_plant():
    model = metampc.Dynamics.from_callable(lambda x, u: np.array([x[1], -x[0] + u[0]]), 2, 1)
    plant = metampc.Plant.from_dynamics(model, [-1.0], [1.0])
    plant.reset(np.array([1.0, 0.0]))
    states = plant.rollout(np.zeros((50, 1)))
    assert states.shape == (50, 2)
    t = 0.02 * np.arange(1, 51)
    np.testing.assert_allclose(states[:, 0], np.cos(t), atol=1e-9)


def test_task_families_and_trials():
    cart = metampc.cartpole_tasks()
    assert len(cart) == 10 and cart[0]["cart_mass"] == pytest.approx(0.66 * 0.75)
    metampc.Dynamics.cartpole(metampc.CartPoleParams(**cart[3]))
    metampc.Plant.rapier_cartpole(params=metampc.CartPoleParams(**cart[3]))
    quad = metampc.quadrotor_tasks()
    assert len(quad) == 100
    metampc.Plant.rapier_quadrotor(params=metampc.QuadrotorParams(**quad[57]))
    assert metampc.van_der_pol_tasks() == pytest.approx([i / 10 for i in range(11)])
    drawn = metampc.cartpole_tasks(count=5, seed=2)
    assert len(drawn) == 5 and drawn == metampc.cartpole_tasks(count=5, seed=2)
    dist = metampc.InitialStateDistribution.cartpole_stabilization()
    x = metampc.Trial(7).initial_state(dist)
    np.testing.assert_array_equal(x, dist.sample(7))
    assert np.all(x >= dist.lower) and np.all(x <= dist.upper)
    assert metampc.Trial(7).noise_seed != metampc.Trial(8).noise_seed
    with pytest.raises(metampc.ConfigurationError):
        metampc.InitialStateDistribution([1.0], [0.0])
