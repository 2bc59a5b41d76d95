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
