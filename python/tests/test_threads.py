"""The GIL is released during real work: while ONE long metampc call runs in a thread, another
Python thread keeps running through the whole of it.

Each test times a single call of half a second or more (its workload doubled until it lasts
that long, whatever the machine's speed) and checks that this thread made progress in every tenth
of it. A call that held the GIL would block this thread for its whole length: the interpreter's
switch interval only hands the GIL over between bytecodes, and a call into Rust runs none, so
every slice but the first and the last would be empty. (Many short calls from a
Python loop would not tell: the loop itself gives the GIL away between them.)"""

import tempfile
import threading
import time

import numpy as np

import metampc


def ticks_during(call) -> tuple[list[float], float, float]:
    """Times at which this thread ran while `call` ran in another thread, and when `call`
    started and ended."""
    interval: dict[str, float] = {}
    go = threading.Event()

    def worker() -> None:
        go.wait()
        interval["start"] = time.perf_counter()
        call()
        interval["end"] = time.perf_counter()

    thread = threading.Thread(target=worker)
    thread.start()
    ticks, n = [], 0
    go.set()
    while thread.is_alive():
        n += 1
        if n % 256 == 0:
            ticks.append(time.perf_counter())
    thread.join()
    return ticks, interval["start"], interval["end"]


def assert_progress_throughout(make_call, min_seconds: float = 0.5, max_doublings: int = 8) -> None:
    """Runs `make_call(scale)()` with `scale` doubled until the call lasts `min_seconds`, so the
    check does not depend on how fast the machine is, then checks every tenth of that call."""
    scale = 1
    for _ in range(max_doublings + 1):
        ticks, start, end = ticks_during(make_call(scale))
        if end - start > min_seconds:
            break
        scale *= 2
    assert end - start > min_seconds, f"the call took {end - start:.3f} s at scale {scale}, too short to tell"
    counts, _ = np.histogram(ticks, np.linspace(start, end, 11))
    assert (counts[1:-1] > 0).all(), f"ticks per tenth of the call: {counts.tolist()}"


def test_an_experiment_releases_the_gil():
    meta = metampc.Mlp([5, 64, 64, 64, 2], seed=0)
    assert_progress_throughout(
        lambda scale: lambda: metampc.run_cartpole(meta, {"trials": 6 * scale, "duration": 3.0}))


def test_one_long_solve_releases_the_gil():
    model = metampc.ResidualDynamics(metampc.Dynamics.quadrotor_nominal(), metampc.Mlp([8, 64, 64, 64, 3], seed=0))
    x = np.array([0.3, 0.0, 0.8, 0.0, 0.1, 0.0])

    def make_call(scale: int):
        ocp = metampc.Ocp(
            6, 2, np.array([5, 0.1, 5, 0.1, 0.1, 0.1]), np.array([0.1, 0.1]), horizon=1000 * scale,
            dt=0.05, input_lower=np.full(2, 0.05632), input_upper=np.full(2, 0.29668))
        # From the rollout of the untrained network (not the held state), over a horizon long
        # enough for one SQP solve to take over half a second.
        solver = metampc.RtiSolver(ocp, model, metampc.RtiSettings(initial_plan=metampc.InitialPlan.ROLLOUT))
        solver.set_reference(np.array([0, 0, 1, 0, 0, 0.0]), np.full(2, 0.0874))
        solver.initialize(x, np.full(2, 0.09))
        return lambda: solver.solve(x)

    assert_progress_throughout(make_call)


def test_one_meta_training_releases_the_gil():
    tasks = metampc.cartpole_tasks()[::4]
    data = metampc.collect_cartpole_dataset({"episodes_per_task": 1, "duration": 1.0}, tasks)

    def make_call(scale: int):
        config = {"iterations": 3000 * scale, "layer_sizes": [5, 64, 64, 64, 2], "k": 20}

        def call() -> None:
            with tempfile.TemporaryDirectory() as cache:
                metampc.meta_train("gil", data, config, cache)

        return call

    assert_progress_throughout(make_call)


def busy_while(call, attempts, min_seconds=0.8):
    """Runs `call` in a thread and, once it has had 0.1 s to start, makes each of `attempts`
    from this thread while it runs (each attempt repeated until the call ends). Returns the
    exceptions per attempt, and what the thread raised (None if nothing)."""
    started, outcome = threading.Event(), {}

    def worker():
        started.set()
        t0 = time.perf_counter()
        try:
            call()
        except BaseException as e:  # noqa: BLE001 - reported to the test
            outcome["error"] = e
        outcome["seconds"] = time.perf_counter() - t0

    thread = threading.Thread(target=worker)
    thread.start()
    started.wait()
    time.sleep(0.1)
    raised = {name: [] for name in attempts}
    while thread.is_alive():
        for name, attempt in attempts.items():
            try:
                attempt()
            except Exception as e:  # noqa: BLE001 - checked by the test
                raised[name].append(e)
        time.sleep(0.02)
    thread.join()
    assert outcome["seconds"] > min_seconds, f"the call took {outcome['seconds']:.3f} s, too short to tell"
    return raised, outcome.get("error")


def assert_concurrent_use(raised, cls_name):
    for name, errors in raised.items():
        assert errors, f"{name}: no error while another thread used the {cls_name}"
        for e in errors:
            assert type(e) is metampc.ConcurrentUseError, f"{name}: {type(e).__name__}: {e}"
            assert isinstance(e, metampc.MetampcError) and isinstance(e, RuntimeError)
            assert f"one {cls_name} per thread" in str(e) and "another thread" in str(e), str(e)


def test_a_solver_shared_by_two_threads_raises_a_typed_error():
    x = np.array([0.3, 0.0, 0.8, 0.0, 0.1, 0.0])

    def make_solver(horizon: int, width: int) -> metampc.RtiSolver:
        model = metampc.ResidualDynamics(metampc.Dynamics.quadrotor_nominal(),
                                         metampc.Mlp([8, width, width, width, 3], seed=0))
        ocp = metampc.Ocp(6, 2, np.array([5, 0.1, 5, 0.1, 0.1, 0.1]), np.array([0.1, 0.1]), horizon=horizon,
                          dt=0.05, input_lower=np.full(2, 0.05632), input_upper=np.full(2, 0.29668))
        solver = metampc.RtiSolver(ocp, model, metampc.RtiSettings(initial_plan=metampc.InitialPlan.ROLLOUT))
        solver.set_reference(np.array([0, 0, 1, 0, 0, 0.0]), np.full(2, 0.0874))
        solver.initialize(x, np.full(2, 0.09))
        return solver

    # A solve lasting over twice what busy_while needs, on any machine: the horizon grows to
    # its limit (10 000 intervals), then the network widens.
    sizes = [(2500, 64), (5000, 64), (10_000, 64), (10_000, 128), (10_000, 256), (10_000, 512)]
    for horizon, width in sizes:
        t0 = time.perf_counter()
        make_solver(horizon, width).solve(x)
        if time.perf_counter() - t0 > 1.6:
            break
    solver = make_solver(horizon, width)
    raised, error = busy_while(lambda: solver.solve(x), {
        "step": lambda: solver.step(x),
        "last_report": lambda: solver.last_report,
        "set_reference": lambda: solver.set_reference(np.zeros(6), np.full(2, 0.0874)),
    })
    assert error is None, error
    assert_concurrent_use(raised, "RtiSolver")
    assert solver.step(x).shape == (2,)  # usable again once the other thread is done


def test_an_mlp_and_its_optimizer_shared_by_two_threads_raise_a_typed_error():
    mlp, adam = metampc.Mlp([4, 256, 256, 2], seed=0), metampc.Adam(1e-3)
    rng = np.random.default_rng(0)
    x, y = rng.random((512, 4)), rng.random((512, 2))
    steps = 2
    while True:  # as many steps as take over a second, whatever the machine's speed
        t0 = time.perf_counter()
        mlp.copy().fit(metampc.Adam(1e-3), x, y, steps=steps)
        if time.perf_counter() - t0 > 0.25:
            break
        steps *= 2
    raised, error = busy_while(lambda: mlp.fit(adam, x, y, steps=4 * steps), {
        "forward": lambda: mlp(x[:1]),
        "params": lambda: mlp.params,
        "as an argument": lambda: metampc.Maml(mlp),
        "optimizer step": lambda: adam.step(np.zeros(3), np.zeros(3)),
    })
    assert error is None, error
    assert_concurrent_use({k: v for k, v in raised.items() if k != "optimizer step"}, "Mlp")
    assert_concurrent_use({"optimizer step": raised["optimizer step"]}, "Adam")
    assert mlp(x[:1]).shape == (1, 2) and adam.steps == 4 * steps


def test_one_object_per_thread_runs_side_by_side():
    rng = np.random.default_rng(1)
    x, y = rng.random((256, 4)), rng.random((256, 2))
    nets = [metampc.Mlp([4, 64, 64, 2], seed=0) for _ in range(2)]
    reports = []
    threads = [threading.Thread(target=lambda n=n: reports.append(n.fit(metampc.Adam(1e-3), x, y, steps=200)))
               for n in nets]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(reports) == 2 and all(r.steps == 200 for r in reports)
    assert np.array_equal(nets[0].params, nets[1].params)
