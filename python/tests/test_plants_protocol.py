"""The simulator protocol: a Python object as a metampc plant, and its failures as typed errors
or episode ends, never a crash."""

from __future__ import annotations

import numpy as np
import pytest

import metampc
from metampc.plants import SimulatorPlant


class Cart:
    """A double integrator at 50 Hz that can be told to misbehave."""

    control_period = 0.02

    def __init__(self, nan_after=None, raise_after=None, state_len=2):
        self.x = np.zeros(2)
        self.steps = 0
        self.nan_after, self.raise_after, self.state_len = nan_after, raise_after, state_len
        self.inputs = []

    def reset(self, x0):
        self.x = np.array(x0, dtype=float)
        self.steps = 0

    def step(self, u):
        self.inputs.append(float(u[0]))
        self.x = self.x + 0.02 * np.array([self.x[1], u[0]])
        self.steps += 1
        if self.raise_after is not None and self.steps >= self.raise_after:
            raise RuntimeError("the simulator exploded")
        if self.nan_after is not None and self.steps >= self.nan_after:
            self.x[1] = np.nan

    def measure(self):
        return np.resize(self.x, self.state_len)


def plant_of(sim, **settings):
    return metampc.Plant.from_simulator(sim, 2, [-1.0], [1.0], metampc.PlantSettings(**settings))


def test_a_python_simulator_gets_the_bookkeeping_of_our_plants():
    sim = Cart()
    assert isinstance(sim, SimulatorPlant)
    plant = plant_of(sim, noise_std=[0.1, 0.0], noise_seed=4)
    plant.reset(np.array([0.0, 0.5]))
    out = plant.step(np.array([3.0]))
    assert out.saturated and out.running
    assert sim.inputs == [1.0]  # saturated before it reached the simulator
    np.testing.assert_allclose(plant.state, [0.01, 0.52])
    y = plant.measure()
    assert y[0] != plant.state[0] and y[1] == plant.state[1]
    assert plant.time == pytest.approx(0.02)
    with pytest.raises(metampc.BadInputError):
        plant.step(np.array([np.nan]))


def test_a_simulator_that_returns_nan_ends_the_episode_with_a_status():
    plant = plant_of(Cart(nan_after=2))
    plant.reset(np.zeros(2))
    assert plant.step(np.array([0.1])).running
    out = plant.step(np.array([0.1]))
    assert out.status == metampc.EpisodeStatus.NON_FINITE and not out.running
    with pytest.raises(metampc.SolverError, match="episode has ended"):
        plant.step(np.array([0.1]))


def test_exceptions_and_wrong_shapes_are_typed_errors():
    plant = plant_of(Cart(raise_after=1))
    plant.reset(np.zeros(2))
    with pytest.raises(metampc.SolverError, match="the simulator exploded") as err:
        plant.step(np.array([0.1]))
    assert "RuntimeError" in str(err.value) and "Traceback" in str(err.value)
    short = plant_of(Cart(state_len=1))
    with pytest.raises(metampc.BadInputError, match=r"measure\(\): expected length 2, got 1"):
        short.reset(np.zeros(2))

    class NoPeriod:
        def reset(self, x0): ...

    with pytest.raises(metampc.SolverError, match="control_period"):
        metampc.Plant.from_simulator(NoPeriod(), 2, [-1.0], [1.0])
    with pytest.raises(metampc.ConfigurationError, match="control_period"):
        plant_of(Cart(), control_rate=100.0)
    with pytest.raises(metampc.ConfigurationError, match="dimensions"):
        metampc.Plant.from_simulator(Cart(), 10**9, [-1.0], [1.0])


class NanCartPole:
    """Our cart-pole equations, which turn NaN after `nan_after` steps."""

    control_period = 0.02

    def __init__(self, nan_after, raise_after=None):
        self.model = metampc.Dynamics.cartpole()
        self.nan_after, self.raise_after = nan_after, raise_after
        self.steps = 0

    def reset(self, x0):
        self.x, self.steps = np.array(x0), 0

    def step(self, u):
        self.x = self.model.rk4_step(self.x, u, 0.02, 5)[0]
        self.steps += 1
        if self.raise_after is not None and self.steps >= self.raise_after:
            raise ValueError("lost contact with the simulator")
        if self.steps >= self.nan_after:
            self.x = np.full(4, np.nan)

    def measure(self):
        return self.x


def test_in_the_experiments_a_nan_is_a_crash_and_an_exception_stops_the_run():
    init = metampc.Mlp([5, 64, 64, 64, 2], seed=0)
    config = {"trials": 2, "duration": 1.0, "controllers": [{"variant": "nominal", "every_step": False}]}
    seeds = []

    def factory(seed, *, system, experiment, control_period, substeps, gravity):
        assert (system, experiment, control_period, substeps) == ("cartpole", "cartpole", 0.02, 5)
        assert gravity == pytest.approx(9.81)
        seeds.append(seed)
        return NanCartPole(nan_after=10)

    r = metampc.run_cartpole(init, config, plant=factory)
    assert sorted(seeds) == [1, 2]
    (nominal,) = r["controllers"]
    assert nominal["crashes"] == 2
    assert "non-finite" in nominal["trials"][0]["ended_early"]
    with pytest.raises(metampc.SolverError, match="lost contact"):
        metampc.run_cartpole(init, config, plant=lambda seed, **_: NanCartPole(99, raise_after=3))
    with pytest.raises(metampc.BadInputError, match="callable"):
        metampc.run_cartpole(init, config, plant=42)


def test_runs_on_python_plants_are_deterministic():
    """One plant per trial, built for its seed: the same seeds give the same numbers, whatever
    order the worker threads take the trials in."""
    init = metampc.Mlp([5, 64, 64, 64, 2], seed=0)
    config = {"trials": 3, "duration": 1.0, "controllers": [{"variant": "mlp", "every_step": False}]}
    runs = [metampc.run_cartpole(init, config, plant=lambda seed, **_: NanCartPole(nan_after=10**9)) for _ in range(2)]
    a, b = (r["controllers"][0]["trials"] for r in runs)
    assert [t["mean_position_error"] for t in a] == [t["mean_position_error"] for t in b]
    assert not any(t["crashed"] for t in a)
