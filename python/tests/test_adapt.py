"""Adaptation bindings: labels, updates and guards of the Adapter, the three controllers, the
background mode, and a control loop written in Python that reproduces the Rust experiment."""

import numpy as np
import pytest

import metampc

DT = 0.02


def drive(plant, steps, seed=0):
    """Measured states and applied inputs of an open-loop run with random forces."""
    rng = np.random.default_rng(seed)
    xs, us = [plant.measure()], []
    for _ in range(steps):
        u = rng.uniform(-3.0, 3.0, size=1)
        plant.step(u)
        us.append(u)
        xs.append(plant.measure())
    return xs, us


def test_labels_are_backward_differences_minus_the_nominal():
    nominal = metampc.Dynamics.cartpole_nominal()
    config = metampc.AdapterConfig(schedule=metampc.UpdateSchedule.manual(), batch_size=10)
    adapter = metampc.Adapter(nominal, metampc.Mlp([5, 16, 2], seed=1), DT, config)
    plant = metampc.Plant.rapier_cartpole()
    plant.reset(np.array([0.0, 0.0, 0.05, 0.0]))
    xs, us = drive(plant, 12)
    for x, u in zip(xs, us):
        adapter.observe(x, u)
    inputs, targets = adapter.newest_samples(5)
    assert inputs.shape == (5, 5) and targets.shape == (5, 2)
    for j, k in enumerate(range(len(us) - 6, len(us) - 1)):
        expected = (xs[k + 1][[1, 3]] - xs[k][[1, 3]]) / DT - nominal(xs[k], us[k])[[1, 3]]
        np.testing.assert_allclose(inputs[j], np.concatenate([xs[k], us[k]]), rtol=0, atol=0)
        np.testing.assert_allclose(targets[j], expected, rtol=1e-12, atol=1e-12)


def test_updates_run_on_schedule_reduce_the_loss_and_hand_over_weights():
    nominal = metampc.Dynamics.cartpole_nominal()
    mlp = metampc.Mlp([5, 32, 2], seed=3)
    adapter = metampc.Adapter(nominal, mlp, DT, metampc.AdapterConfig(schedule=metampc.UpdateSchedule.period(0.2)))
    plant = metampc.Plant.rapier_cartpole()
    plant.reset(np.array([0.0, 0.0, 0.05, 0.0]))
    xs, us = drive(plant, 60)
    reports = []
    for x, u in zip(xs, us):
        event = adapter.observe(x, u)
        if event.update is not None:
            reports.append(event.update)
            report, weights = adapter.poll()
            assert weights is not None and weights.shape == (mlp.num_params,)
    # 20 samples first exist at step 21 (K = 20), then one update every 10 steps.
    assert len(reports) == 4
    assert all(r.outcome == metampc.UpdateOutcome.ACCEPTED and r.samples == 20 and r.epochs == 20 for r in reports)
    assert all(r.loss_after < r.loss_before for r in reports)
    assert adapter.stats.accepted == 4 and adapter.stats.weights_delivered == 4


def test_guard_discards_updates_that_diverge():
    nominal = metampc.Dynamics.cartpole_nominal()
    config = metampc.AdapterConfig(schedule=metampc.UpdateSchedule.manual(), optimizer=metampc.AdamConfig(lr=10.0), max_loss_ratio=1.0)
    adapter = metampc.Adapter(nominal, metampc.Mlp([5, 32, 2], seed=3), DT, config)
    plant = metampc.Plant.rapier_cartpole()
    plant.reset(np.array([0.0, 0.0, 0.05, 0.0]))
    xs, us = drive(plant, 30)
    for x, u in zip(xs, us):
        adapter.observe(x, u)
    event = adapter.update_now()
    assert event.update is not None and event.update.outcome != metampc.UpdateOutcome.ACCEPTED
    assert adapter.poll() == (None, None)
    assert adapter.stats.accepted == 0


def test_adapter_bad_input():
    nominal = metampc.Dynamics.cartpole_nominal()
    with pytest.raises(metampc.ConfigurationError, match="mlp"):
        metampc.Adapter(nominal, metampc.Mlp([4, 8, 2]), DT)
    with pytest.raises(metampc.ConfigurationError, match="buffer_capacity"):
        metampc.AdapterConfig(batch_size=50, buffer_capacity=10)
    with pytest.raises(metampc.ConfigurationError):
        metampc.UpdateSchedule.period(-1.0)
    adapter = metampc.Adapter(nominal, metampc.Mlp([5, 8, 2]), DT)
    with pytest.raises(metampc.BadInputError):
        adapter.observe(np.array([0.0, np.inf, 0.0, 0.0]), np.zeros(1))


def make_controller(variant, mode=metampc.UpdateMode.INLINE):
    config = metampc.AdapterConfig(schedule=metampc.UpdateSchedule.period(0.2), mode=mode)
    mlp = metampc.Mlp([5, 64, 64, 64, 2], seed=metampc.Trial(1).network_seed)
    return metampc.AdaptiveController(variant, metampc.Ocp.paper_cartpole(), metampc.Dynamics.cartpole_nominal(), mlp, config)


def run(controller, steps, seed=1):
    plant = metampc.Plant.rapier_cartpole()
    x0 = metampc.Trial(seed).initial_state(metampc.InitialStateDistribution.cartpole_stabilization())
    plant.reset(x0)
    x = plant.measure()
    controller.start_episode(x, np.zeros(1))
    out, events = np.zeros(1), []
    for _ in range(steps):
        controller.step(x, out=out)
        events.append(controller.last_report)
        if not plant.step(out).running:
            break
        x = plant.measure()
    return plant, events


def test_three_variants():
    nominal = make_controller(metampc.Variant.NOMINAL)
    _, events = run(nominal, 50)
    assert nominal.adapter_stats is None
    assert all(e.adaptation.update is None for e in events)
    mlp = make_controller(metampc.Variant.MLP)
    before = mlp.weights
    _, events = run(mlp, 50)
    assert sum(e.adaptation.update is not None for e in events) == 3
    assert sum(e.adaptation.weights_arrived for e in events) >= 2
    assert not np.array_equal(before, mlp.weights)
    assert mlp.variant == metampc.Variant.MLP
    assert mlp.predicted_states.shape == (21, 4) and mlp.predicted_inputs.shape == (20, 1)


def test_background_mode_delivers_weights_without_blocking():
    controller = make_controller(metampc.Variant.MLP, metampc.UpdateMode.BACKGROUND)
    _, events = run(controller, 100)
    controller.wait_idle()
    assert any(e.adaptation.update_started for e in events)
    assert controller.adapter_stats.updates >= 1
    assert any(e.adaptation.weights_arrived for e in events)


def test_python_loop_reproduces_the_rust_experiment():
    """A control loop written here (plant, controller, noise as the experiment sets them) gives
    exactly the trial that `run_cartpole` computes in Rust."""
    config = {"trials": 1, "duration": 2.0, "controllers": [{"variant": "mlp", "every_step": False}]}
    meta = metampc.Mlp([5, 64, 64, 64, 2], seed=0)  # unused by the MLP variant
    rust = metampc.run_cartpole(meta, config)["controllers"][0]
    controller = make_controller(metampc.Variant.MLP)
    settings = metampc.PlantSettings(
        noise_seed=metampc.Trial(1).noise_seed, state_lower=[-10.0, -50.0, -100.0, -100.0], state_upper=[10.0, 50.0, 100.0, 100.0]
    )
    plant = metampc.Plant.rapier_cartpole(params=metampc.CartPoleParams(), settings=settings)
    x0 = metampc.Trial(1).initial_state(metampc.InitialStateDistribution.cartpole_stabilization())
    plant.reset(x0)
    x = plant.measure()
    controller.start_episode(x, np.zeros(1))
    states = [plant.state]
    for _ in range(100):
        u = controller.step(x)
        plant.step(u)
        states.append(plant.state)
        x = plant.measure()
    np.testing.assert_array_equal(np.array(rust["example_states"]), np.array(states))


def test_label_pairing_is_a_setting():
    assert metampc.AdapterConfig().label_pairing == metampc.LabelPairing.PRE_STEP
    config = metampc.AdapterConfig(label_pairing=metampc.LabelPairing.POST_STEP)
    assert config.label_pairing == metampc.LabelPairing.POST_STEP
