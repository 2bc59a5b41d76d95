"""The initial plan of an episode and the nominal fallback, through the public API."""

import numpy as np
import pytest

import metampc as m


def test_the_initial_plan_is_a_setting_holding_by_default():
    assert m.RtiSettings().initial_plan == m.InitialPlan.HOLD
    assert m.RtiSettings(initial_plan=m.InitialPlan.ROLLOUT).initial_plan == m.InitialPlan.ROLLOUT
    x0 = np.array([0.3, -0.1, 0.2, 0.05])
    hold = m.RtiSolver(m.Ocp.paper_cartpole(), m.Dynamics.cartpole())
    hold.initialize(x0, np.array([2.0]))
    np.testing.assert_array_equal(hold.predicted_states, np.tile(x0, (21, 1)))
    np.testing.assert_array_equal(hold.predicted_inputs, np.full((20, 1), 2.0))
    rollout = m.RtiSolver(m.Ocp.paper_cartpole(), m.Dynamics.cartpole(), m.RtiSettings(initial_plan=m.InitialPlan.ROLLOUT))
    rollout.initialize(x0, np.array([2.0]))
    x1, _, _ = m.Dynamics.cartpole().rk4_step(x0, np.array([2.0]), 0.05)
    np.testing.assert_allclose(rollout.predicted_states[1], x1, rtol=1e-13, atol=1e-15)


def test_a_failing_learned_model_degrades_to_the_nominal_one():
    mlp = m.Mlp([5, 16, 16, 2], seed=1)
    mlp.set_params(np.full(mlp.num_params, 1e150))  # the output overflows to infinity
    adapter = m.AdapterConfig(schedule=m.UpdateSchedule.manual())
    x = np.array([0.2, 0.0, 0.05, 0.0])
    for fallback in (True, False):
        c = m.AdaptiveController(
            m.Variant.MLP, m.Ocp.paper_cartpole(), m.Dynamics.cartpole_nominal(), mlp, adapter, nominal_fallback=fallback
        )
        c.start_episode(x, np.zeros(1))
        u = c.step(x)
        assert np.all(np.isfinite(u))
        r = c.last_report
        if fallback:
            assert r.model == m.ModelInUse.NOMINAL
            assert r.learned_failure == m.QpFailure.LINEARIZATION_FAILED
            assert r.mpc.status == m.SolverStatus.SOLVED
        else:
            assert r.model == m.ModelInUse.LEARNED
            assert r.learned_failure is None
            assert r.mpc.status == m.SolverStatus.FALLBACK


def test_the_experiments_take_the_mpc_settings_and_the_fallback_switch():
    config = m.paper_config()["quadrotor_stabilization"]
    assert config["mpc"]["initial_plan"] == "hold"
    assert config["nominal_fallback"] is True
    mlp = m.Mlp([8, 64, 64, 64, 3])
    with pytest.raises(m.ConfigurationError):
        m.run_quadrotor(m.QuadrotorTask.STABILIZE, mlp, {"mpc": {"initial_plan": "teleport"}})
    # acados' first iterate is a plan of its own ("guess"); an iterate given with another plan,
    # or of the wrong dimension, is refused before anything runs.
    with pytest.raises(m.ConfigurationError):
        m.run_quadrotor(m.QuadrotorTask.STABILIZE, mlp, {"initial_iterate": [0.0, 0.0, 0.75, 0.0, 0.0, 0.0]})
    with pytest.raises(m.ConfigurationError):
        m.run_quadrotor(m.QuadrotorTask.STABILIZE, mlp, {"mpc": {"initial_plan": "guess"}, "initial_iterate": [0.75]})
