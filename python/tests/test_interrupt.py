"""Ctrl-C stops every long call: each runs in a child process, gets SIGINT once it is under
way, and must raise KeyboardInterrupt within 0.5 s of the signal, leaving the caches whole (a
meta-training then resumes from its checkpoint to the weights of an uninterrupted run).

The latency is measured inside the child, from the moment the parent sent the signal to the
moment the child's `except KeyboardInterrupt` ran (both `time.monotonic()`, one clock for every
process on Linux); that is what the 0.5 s target is asserted on. Separately, the whole child
(interpreter start, imports, the call, the interpreter's exit) has an absolute ceiling of
CEILING seconds: generous so that a loaded 2-core machine does not fail the test, and only
there so that a call that does not stop cannot hang the suite. Every call below would run for
far longer than the test waits if it did not stop, so a child that prints "finished" fails."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import metampc

# Absolute ceiling on one child's life after the signal (s): a hang guard, not the target.
CEILING = 60.0
# The target: KeyboardInterrupt raised this soon after SIGINT (s).
TARGET = 0.5

CHILD = """
import sys, time
import numpy as np
import metampc
{setup}
print("ready", flush=True)
start = time.monotonic()
try:
{call}
except KeyboardInterrupt:
    print("interrupted", time.monotonic(), time.monotonic() - start, flush=True)
    sys.exit(3)
print("finished", flush=True)
"""


def interrupt_child(setup: str, call: str, wait_for=None, delay: float = 0.3):
    """Runs `call` after `setup` in a child; once the child says it is ready (and `wait_for()`
    is true, if given) waits `delay` more, sends SIGINT and returns (latency of the
    KeyboardInterrupt, seconds the call ran before it)."""
    script = CHILD.format(setup=textwrap.dedent(setup), call=textwrap.indent(textwrap.dedent(call), "    "))
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, env=env)
    try:
        assert child.stdout.readline().strip() == "ready", child.stderr.read()
        deadline = time.monotonic() + CEILING
        while wait_for is not None and not wait_for():
            assert child.poll() is None, child.stderr.read()
            assert time.monotonic() < deadline, "the call never reached the point to interrupt"
            time.sleep(0.01)
        time.sleep(delay)
        assert child.poll() is None, f"the call ended before the signal: {child.communicate()}"
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=CEILING)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    lines = out.split()
    assert lines[:1] == ["interrupted"], f"stdout {out!r}, stderr {err[-2000:]}"
    assert child.returncode == 3, err[-2000:]
    latency, ran = float(lines[1]) - sent, float(lines[2])
    return latency, ran


def assert_interrupted(setup: str, call: str, wait_for=None, delay: float = 0.3) -> None:
    latency, ran = interrupt_child(setup, call, wait_for=wait_for, delay=delay)
    # Under way: `wait_for()` saw the call's own output, or else the call had `delay` to start.
    under_way = 0.25 if wait_for is None else delay
    assert ran >= under_way, f"the signal came {ran:.3f} s into the call, before it was under way"
    assert 0.0 <= latency < TARGET, f"KeyboardInterrupt {latency:.3f} s after SIGINT (target {TARGET} s)"


def assert_whole(cache: Path) -> None:
    """Every file of the cache reads back (checksums checked), and no temporary is left."""
    files = [p for p in cache.iterdir() if p.is_file()]
    assert not [p for p in files if p.name.endswith(".tmp")], [p.name for p in files]
    for p in files:
        if p.name.endswith(".checkpoint.safetensors"):
            continue  # read back by the resumed meta_train below
        if "-meta-" in p.name:
            metampc.Mlp.load(p)
        elif p.suffix == ".safetensors":
            metampc.Dataset.load(p)


def test_mlp_fit():
    assert_interrupted(
        "m = metampc.Mlp([4, 256, 256, 2], seed=0); x = np.random.rand(512, 4); y = np.random.rand(512, 2)",
        "m.fit(metampc.Adam(1e-3), x, y, steps=10**7)")


def test_rk4_step_with_many_substeps():
    # 10 000 substeps of a 1024-wide network are 4e10 multiply-adds, seconds even with
    # AVX-512; the signal comes after 0.3 s.
    assert_interrupted(
        """
        model = metampc.ResidualDynamics(metampc.Dynamics.quadrotor_nominal(), metampc.Mlp([8, 1024, 1024, 3], seed=0))
        x, u = np.array([0.3, 0.0, 0.8, 0.0, 0.1, 0.0]), np.full(2, 0.09)
        """,
        "model.rk4_step(x, u, 0.05, substeps=10000)")


def test_rti_solver_solve():
    # An SQP that cannot converge (tolerance 1e-300) over a long horizon: seconds per hundred
    # iterations; the signal comes after 0.3 s.
    assert_interrupted(
        """
        model = metampc.ResidualDynamics(metampc.Dynamics.quadrotor_nominal(), metampc.Mlp([8, 64, 64, 64, 3], seed=0))
        ocp = metampc.Ocp(6, 2, np.ones(6), np.ones(2), horizon=2000, dt=0.05,
                          input_lower=np.full(2, 0.05632), input_upper=np.full(2, 0.29668))
        settings = metampc.RtiSettings(sqp_tolerance=1e-300, sqp_max_iterations=10**6)
        solver = metampc.RtiSolver(ocp, model, settings)
        solver.set_reference(np.array([0, 0, 1, 0, 0, 0.0]), np.full(2, 0.0874))
        x = np.array([0.3, 0.0, 0.8, 0.0, 0.1, 0.0])
        solver.initialize(x, np.full(2, 0.09))
        """,
        "solver.solve(x)")


def test_dataset_collection():
    assert_interrupted("", "metampc.collect_cartpole_dataset()")


def test_van_der_pol_collection():
    assert_interrupted("", "metampc.collect_van_der_pol_dataset({'trajectories': 200, 'duration': 1000.0})")


def test_run_cartpole():
    assert_interrupted("m = metampc.Mlp([5, 64, 64, 64, 2], seed=0)",
                       "metampc.run_cartpole(m, {'trials': 1000})")


def test_run_quadrotor():
    assert_interrupted("m = metampc.Mlp([8, 64, 64, 64, 3], seed=0)",
                       "metampc.run_quadrotor(metampc.QuadrotorTask.TRACK, m, {'trials': 1000})")


def test_run_vanderpol():
    assert_interrupted("m = metampc.Mlp([2, 64, 64, 1], seed=0)",
                       "metampc.run_vanderpol(m, {'trials': 10000})")


@pytest.mark.parametrize("call", [
    "metampc.meta_inits(cache_dir=CACHE)",
    "metampc.run_paper(cache_dir=CACHE, progress=False)",
    "metampc.run_ablations(cache_dir=CACHE, factors=['default'])",
])
def test_cached_pipelines_leave_whole_files(tmp_path, call):
    assert_interrupted(f"CACHE = {str(tmp_path)!r}", call, delay=0.5)
    assert_whole(tmp_path)


def test_sweep(tmp_path):
    # The workers are spawned interpreters: the signal comes once they are training (their
    # cache has a file), and the parent raises once they have stopped too.
    cache = tmp_path / "cache"
    assert_interrupted(
        f"from metampc.sweep import sweep; CACHE = {str(cache)!r}",
        "sweep({'cartpole.trials': [500, 501]}, experiments=['cartpole'], cache_dir=CACHE, max_workers=2)",
        wait_for=lambda: cache.is_dir() and any(cache.iterdir()))
    assert_whole(cache)


def test_meta_train_resumes_from_its_checkpoint(tmp_path):
    config = {"iterations": 1000}
    data = metampc.collect_van_der_pol_dataset()
    cache = tmp_path / "cache"
    checkpoints = lambda: list(cache.glob("*.checkpoint.safetensors")) if cache.is_dir() else []  # noqa: E731
    data.save(tmp_path / "vdp.safetensors")
    assert_interrupted(
        f"d = metampc.Dataset.load({str(tmp_path / 'vdp.safetensors')!r})",
        f"metampc.meta_train('vdp', d, {config!r}, cache_dir={str(cache)!r})",
        wait_for=lambda: bool(checkpoints()), delay=0.05)
    assert_whole(cache)
    assert len(checkpoints()) == 1 and not list(cache.glob("vdp-meta-????????????????.safetensors"))
    resumed, info = metampc.meta_train("vdp", data, config, cache_dir=cache)
    assert info["resumed_from"] is not None and 100 <= info["resumed_from"] < 1000, info
    fresh, info = metampc.meta_train("vdp", data, config, cache_dir=tmp_path / "fresh")
    assert info["resumed_from"] is None
    assert np.array_equal(resumed.params, fresh.params)
