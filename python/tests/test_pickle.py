"""Objects travel: an `Mlp`, the settings and the results pickle (every protocol), copy and
deep-copy, round-trip exactly (floats bit for bit, an Mlp's parameters as the same float64
array), and go through a `multiprocessing` pool and a `ProcessPoolExecutor` (spawned
interpreters, which import metampc before they unpickle)."""

import concurrent.futures
import copy
import copyreg
import multiprocessing
import pickle
import struct

import numpy as np
import pytest

import metampc
from metampc import _pickle

PROTOCOLS = range(pickle.HIGHEST_PROTOCOL + 1)


def state(obj):
    """What an object is made of, recursively, floats as their bits: equal states are equal
    objects (the classes have no `__eq__` of their own)."""
    if isinstance(obj, float):
        return ("float", struct.pack("<d", obj))
    if isinstance(obj, (list, tuple)):
        return tuple(state(o) for o in obj)
    if isinstance(obj, dict):
        return tuple((k, state(v)) for k, v in obj.items())
    if isinstance(obj, np.ndarray):
        return ("array", obj.dtype.str, obj.shape, obj.tobytes())
    reducer = copyreg.dispatch_table.get(type(obj))
    if reducer is not None:
        _, args = reducer(obj)
        return (type(obj).__name__, state(args))
    if hasattr(type(obj), "__reduce__") and type(obj).__module__ == "metampc._metampc":
        _, args = obj.__reduce__()
        return (type(obj).__name__, state(args))
    return obj


def trained_mlp():
    mlp = metampc.Mlp([3, 16, 2], activation=metampc.Activation.TANH, seed=7)
    rng = np.random.default_rng(0)
    report = mlp.fit(metampc.Adam(1e-2), rng.normal(size=(32, 3)), rng.normal(size=(32, 2)), steps=5)
    return mlp, report


def settings():
    clarabel = metampc.ClarabelSettings(iterative_refinement=True, equilibrate=True)
    qp = metampc.QpSettings(tolerance=1.234567891e-6, max_iterations=77, time_limit=0.0123, clarabel=clarabel)
    return [
        metampc.AdamConfig(lr=3.3e-4, betas=(0.8, 0.987654321), eps=1e-7, weight_decay=0.01,
                           decoupled_weight_decay=True),
        metampc.AdapterConfig(schedule=metampc.UpdateSchedule.period(0.1 + 0.2), epochs=7, batch_size=9,
                              buffer_capacity=31, optimizer=metampc.AdamConfig(lr=0.1 + 0.2),
                              loss=metampc.Loss.huber(0.37), mode=metampc.UpdateMode.BACKGROUND,
                              max_loss_ratio=float("inf"), aligned_to_period=True, keep_best_iterate=True,
                              label_pairing=metampc.LabelPairing.POST_STEP),
        clarabel,
        qp,
        metampc.RtiSettings(qp=qp, offline_qp=qp, warm_start=metampc.WarmStart.KEEP,
                            initial_plan=metampc.InitialPlan.ROLLOUT, qp_form=metampc.QpForm.SPARSE,
                            sqp_tolerance=1e-11, sqp_max_iterations=13),
        metampc.PlantSettings(control_rate=47.5, substeps=3, noise_std=[0.1, 1 / 3, 0.0, 2e-9], noise_seed=99,
                              state_lower=[-1.0, -2.0, -3.0, -4.0], state_upper=[1.0, 2.0, 3.0, 4.0]),
        metampc.CartPoleParams(cart_mass=1 / 3, pole_mass=0.1 + 0.2, half_length=0.25, gravity=9.8),
        metampc.QuadrotorParams(mass=0.027 * 0.66, inertia=1.4e-5 / 3, arm_length=0.0397, gravity=9.8,
                                thrust_min=0.0, thrust_max=1 / 3),
        metampc.InitialStateDistribution(np.array([-0.1, -0.2]), np.array([0.3, 1 / 7])),
        metampc.Trial(2**63 + 5),
        metampc.Loss.mse(), metampc.Loss.l1(), metampc.Loss.huber(0.37),
        metampc.UpdateSchedule.period(0.1 + 0.2), metampc.UpdateSchedule.every_step(),
        metampc.UpdateSchedule.manual(),
    ]


def results():
    _, fit = trained_mlp()
    rng = np.random.default_rng(1)
    maml = metampc.Maml(metampc.Mlp([2, 8, 1]), support_size=5, query_size=5)
    tasks = [(rng.normal(size=(10, 2)), rng.normal(size=(10, 1))) for _ in range(3)]
    meta = maml.meta_step(metampc.Mlp([2, 8, 1]), tasks)
    config = metampc.AdapterConfig(schedule=metampc.UpdateSchedule.period(0.1), batch_size=4, buffer_capacity=8)
    controller = metampc.AdaptiveController(metampc.Variant.MLP, metampc.Ocp.paper_cartpole(),
                                            metampc.Dynamics.cartpole_nominal(), metampc.Mlp([5, 16, 2]), config)
    plant = metampc.Plant.rapier_cartpole()
    plant.reset(np.array([0.0, 0.0, 0.2, 0.0]))
    controller.start_episode(plant.measure(), np.zeros(1))
    reports, outcome = [], None
    for _ in range(20):
        u = controller.step(plant.measure())
        reports.append(controller.last_report)
        outcome = plant.step(u)
    updated = next(r for r in reports if r.adaptation.update is not None)
    solver = metampc.RtiSolver(metampc.Ocp.paper_cartpole(), metampc.Dynamics.cartpole_nominal())
    solver.set_reference(np.zeros(4), np.zeros(1))
    solver.initialize(np.array([0.0, 0.0, 0.2, 0.0]), np.zeros(1))
    sqp = solver.solve(np.array([0.0, 0.0, 0.2, 0.0]))
    return [fit, meta, updated, updated.mpc, updated.mpc.timings, updated.adaptation,
            updated.adaptation.update, controller.adapter_stats, sqp, outcome]


def enum_members():
    return [getattr(cls, name) for cls in _pickle.ENUMS for name in dir(cls)
            if not name.startswith("_") and isinstance(getattr(cls, name), cls)]


def test_every_registered_class_and_every_enum_member_is_covered():
    objects = settings() + results()
    kinds = {type(o) for o in objects}
    assert set(_pickle.SETTINGS) <= kinds and set(_pickle.RESULTS) <= kinds
    assert {type(e) for e in enum_members()} == set(_pickle.ENUMS)
    public = {getattr(metampc, n) for n in metampc.__all__ if isinstance(getattr(metampc, n), type)}
    enums = {c for c in public if c.__module__ == "metampc._metampc" and hasattr(c, "__int__")}
    assert enums <= set(_pickle.ENUMS), enums - set(_pickle.ENUMS)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_mlp_round_trips_bit_for_bit(protocol):
    mlp, _ = trained_mlp()
    back = pickle.loads(pickle.dumps(mlp, protocol=protocol))
    assert type(back) is metampc.Mlp and back is not mlp
    assert back.layer_sizes == mlp.layer_sizes and back.activation == mlp.activation
    assert back.params.dtype == np.float64
    assert back.params.view(np.uint64).tolist() == mlp.params.view(np.uint64).tolist()
    x = np.random.default_rng(3).normal(size=(4, 3))
    assert np.array_equal(back(x), mlp(x))
    for c in (copy.copy(mlp), copy.deepcopy(mlp)):
        assert np.array_equal(c.params, mlp.params)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_settings_results_and_enums_round_trip_exactly(protocol):
    for obj in settings() + results() + enum_members():
        back = pickle.loads(pickle.dumps(obj, protocol=protocol))
        assert type(back) is type(obj), obj
        assert state(back) == state(obj), (obj, back)
        assert repr(back) == repr(obj)
        assert state(copy.deepcopy(obj)) == state(obj)
    for member in enum_members():
        assert pickle.loads(pickle.dumps(member, protocol=protocol)) == member


def test_a_round_trip_changes_no_behaviour():
    config = settings()[1]
    back = pickle.loads(pickle.dumps(config))
    assert back.loss.name == "huber" and back.max_loss_ratio == float("inf")
    assert repr(back.schedule) == "UpdateSchedule.period(0.30000000000000004)"
    loss = pickle.loads(pickle.dumps(metampc.Loss.huber(0.37)))
    p, t = np.array([[0.0, 2.0]]), np.array([[0.1, 0.0]])
    assert loss(p, t) == metampc.Loss.huber(0.37)(p, t) != metampc.Loss.huber(1.0)(p, t)


def test_objects_that_hold_a_solver_refuse_to_pickle():
    solver = metampc.RtiSolver(metampc.Ocp.paper_cartpole(), metampc.Dynamics.cartpole_nominal())
    with pytest.raises(TypeError):
        pickle.dumps(solver)


def _forward_and_fit(mlp, settings, x):
    """In a worker: uses what it was sent and sends back new objects."""
    y = mlp(x)
    report = mlp.fit(metampc.Adam(settings.lr, betas=settings.betas), x, np.zeros((len(x), 2)), steps=2)
    return mlp, y, report, settings


def check_worker_results(sent, results, x):
    mlp, config = sent
    for back, y, report, config_back in results:
        assert np.array_equal(y, mlp(x))
        local = mlp.copy()
        expected = local.fit(metampc.Adam(config.lr, betas=config.betas), x, np.zeros((len(x), 2)), steps=2)
        assert back.params.view(np.uint64).tolist() == local.params.view(np.uint64).tolist()
        assert state(report) == state(expected) and state(config_back) == state(config)


def test_through_a_process_pool_executor():
    mlp, _ = trained_mlp()
    config, x = settings()[0], np.random.default_rng(5).normal(size=(6, 3))
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(2, mp_context=context) as pool:
        results = list(pool.map(_forward_and_fit, [mlp, mlp], [config, config], [x, x]))
    check_worker_results((mlp, config), results, x)


def test_through_a_multiprocessing_pool():
    mlp, _ = trained_mlp()
    config, x = settings()[0], np.random.default_rng(6).normal(size=(6, 3))
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        results = pool.starmap(_forward_and_fit, [(mlp, config, x)] * 2)
    check_worker_results((mlp, config), results, x)
