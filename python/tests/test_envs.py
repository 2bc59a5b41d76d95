"""The gymnasium environments: the official checker, seeding, trials, termination."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import metampc
import metampc.envs

IDS = list(metampc.envs.ENVIRONMENTS)


@pytest.mark.parametrize("env_id", IDS)
def test_environment_checker(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_reset_is_seeded_and_steps_are_deterministic(env_id):
    def rollout(seed):
        env = gym.make(env_id, noise_std=0.01)
        obs, _ = env.reset(seed=seed)
        trace = [obs]
        env.action_space.seed(seed)
        for _ in range(20):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            trace.append(np.append(obs, reward))
            if terminated:
                break
        return trace

    a, b, c = rollout(5), rollout(5), rollout(6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])


def test_trial_option_and_parameters():
    env = gym.make("metampc/CartPole-v0", cart_mass=1.5, analytic=True)
    obs, info = env.reset(options={"trial": 3})
    expected = metampc.Trial(3).initial_state(metampc.InitialStateDistribution.cartpole_stabilization())
    np.testing.assert_array_equal(obs, expected)
    obs, _ = env.reset(options={"initial_state": [0.0, 0.0, 0.0, 0.0]})
    _, reward, terminated, truncated, _ = env.step(np.zeros(1))
    assert reward == 0.0 and not terminated and not truncated


def test_termination_and_truncation():
    env = gym.make("metampc/CartPole-v0")
    env.reset(options={"initial_state": [9.9, 5.0, 0.0, 0.0]})
    terminated = False
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(np.array([10.0]))
        if terminated:
            break
    assert terminated and info["status"] == metampc.EpisodeStatus.OUT_OF_BOUNDS
    env = gym.make("metampc/VanDerPol-v0")
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        _, _, terminated, truncated, _ = env.step(np.zeros(1))
        if terminated or truncated:
            break
    assert truncated and steps == 500


def test_tracking_observation_has_the_reference():
    env = gym.make("metampc/QuadrotorTrack-v0")
    obs, _ = env.reset(seed=1)
    assert obs.shape == (12,)
    np.testing.assert_allclose(obs[6:], metampc.circle_reference(0.0))
    obs, *_ = env.step(np.full(2, 0.14))
    np.testing.assert_allclose(obs[6:], metampc.circle_reference(0.02))
