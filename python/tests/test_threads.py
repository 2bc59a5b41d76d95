"""The GIL is released during real work: a Python thread keeps running while another thread
is inside a long metampc call, and two solvers in two threads overlap in time."""

import threading
import time

import numpy as np

import metampc


def progress_during(call) -> tuple[int, float]:
    """Counter increments made by this thread while `call` runs in another one."""
    started, done = threading.Event(), threading.Event()

    def worker():
        started.set()
        call()
        done.set()

    thread = threading.Thread(target=worker)
    thread.start()
    started.wait()
    count, t0 = 0, time.perf_counter()
    while not done.is_set():
        count += 1
    elapsed = time.perf_counter() - t0
    thread.join()
    return count, elapsed


def test_python_threads_progress_during_an_experiment():
    meta = metampc.Mlp([5, 64, 64, 64, 2], seed=0)
    count, elapsed = progress_during(lambda: metampc.run_cartpole(meta, {"trials": 4, "duration": 2.0}))
    assert elapsed > 0.05, "the call was too short to tell"
    # A thread holding the GIL would let this loop run only at the 5 ms switch points of the
    # interpreter; released, it spins freely (millions of iterations per second).
    assert count / elapsed > 2e4, f"{count} iterations in {elapsed:.3f} s"


def test_python_threads_progress_during_solver_steps():
    solver = metampc.RtiSolver(metampc.Ocp.paper_quadrotor(), metampc.ResidualDynamics(
        metampc.Dynamics.quadrotor_nominal(), metampc.Mlp([8, 64, 64, 64, 3], seed=0)))
    x = np.array([0.3, 0.0, 0.8, 0.0, 0.1, 0.0])
    solver.initialize(x, np.full(2, 0.09))

    def steps():
        for _ in range(200):
            solver.solve(x)

    count, elapsed = progress_during(steps)
    assert count / elapsed > 2e4, f"{count} iterations in {elapsed:.3f} s"


def test_maml_releases_the_gil():
    mlp = metampc.Mlp([8, 64, 64, 64, 3], seed=0)
    maml = metampc.Maml(mlp, inner_lr=1e-2, support_size=20, query_size=20, threads=1)
    rng = np.random.default_rng(0)
    tasks = [(rng.normal(size=(40, 8)), rng.normal(size=(40, 3))) for _ in range(10)]

    def train():
        for _ in range(100):
            maml.meta_step(mlp, tasks)

    count, elapsed = progress_during(train)
    assert count / elapsed > 2e4, f"{count} iterations in {elapsed:.3f} s"
