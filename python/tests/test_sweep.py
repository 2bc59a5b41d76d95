"""Sweeps: a 4-point grid on a reduced cart-pole study gives, on the local process pool and on a
real local Ray instance (shared cache, and inits shipped through the object store), results
bitwise equal to direct run_* calls with the same configs (wall-clock fields aside). So does a
sweep whose worker is SIGKILLed mid-point (the pool is rebuilt, or Tune restarts the trial), and
one resumed from the file of an earlier run, whose finished points are read back, not rerun."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import metampc
from metampc.sweep import grid, point_config, sweep

BASE = {
    "cartpole.trials": 2,
    "cartpole.duration": 1.0,
    "cartpole_data.episodes_per_task": 1,
    "cartpole_data.duration": 4.0,
    "cartpole_meta.iterations": 60,
}
SPACE = {"cartpole.adaptation.optimizer.lr": [1e-3, 2e-3], "cartpole.first_seed": [1, 5]}
WALL_CLOCK = {"mean_step_us", "max_step_us", "mean_update_us"}


def comparable(value):
    """The result as JSON text without its wall-clock fields."""

    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if k not in WALL_CLOCK}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return v

    return json.dumps(strip(value), sort_keys=True)


def complete_lines(path):
    """The lines of ``path`` that end in a newline (a line being written does not count)."""
    try:
        return path.read_text().split("\n")[:-1]
    except FileNotFoundError:
        return []


def assert_whole_and_equal(path, direct, keys, edited=()):
    """``path`` holds every point in grid order, each equal to the direct call's result (or, for
    the indices in ``edited``, carrying the test's mark), under the keys of an uninterrupted run,
    and no temporary file is left beside it."""
    entries = [json.loads(line) for line in complete_lines(path)]
    assert path.read_text().endswith("\n")
    assert [e["point"] for e in entries] == grid(SPACE)
    assert [e["key"] for e in entries] == keys
    for i, e in enumerate(entries):
        assert e["results"]["cartpole"].pop("edited", False) == (i in edited)
        assert comparable(e["results"]["cartpole"]) == direct[i]
    assert [p.name for p in path.parent.iterdir() if p.name.endswith(".tmp")] == []


def descendants():
    """The pids of every process under this one (Linux /proc)."""
    found, parents = [], [os.getpid()]
    while parents:
        for children in Path(f"/proc/{parents.pop()}/task").glob("*/children"):
            try:
                pids = [int(p) for p in children.read_text().split()]
            except OSError:
                continue
            found += pids
            parents += pids
    return found


def cmdline(pid):
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


class Killer(threading.Thread):
    """Once ``output`` holds more than ``written`` lines and worker processes (those whose
    command line contains ``marker``) run, freezes them (SIGSTOP), gives the driver time to
    write what was in flight, and, if points are still missing, SIGKILLs one (or all) of them
    and lets the others go on. ``killed`` lists the pids it killed."""

    def __init__(self, output, marker, written, kill_all=False):
        super().__init__(daemon=True)
        self.output, self.marker, self.written, self.kill_all = output, marker, written, kill_all
        self.killed = []
        self.stopped = threading.Event()

    def run(self):
        while not self.stopped.wait(0.005):
            if len(complete_lines(self.output)) > self.written:
                workers = [p for p in descendants() if self.marker in cmdline(p)]
                if workers:
                    break
        else:
            return
        self.signal(workers, signal.SIGSTOP)
        time.sleep(0.5)
        if len(complete_lines(self.output)) < len(grid(SPACE)):
            self.killed = workers if self.kill_all else workers[:1]
            self.signal(self.killed, signal.SIGKILL)
        self.signal([p for p in workers if p not in self.killed], signal.SIGCONT)

    @staticmethod
    def signal(pids, number):
        for pid in pids:
            try:
                os.kill(pid, number)
            except ProcessLookupError:
                pass

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stopped.set()
        self.join()


@pytest.fixture(scope="module")
def direct(tmp_path_factory):
    cache = tmp_path_factory.mktemp("direct-cache")
    out = []
    for point in grid(SPACE):
        config = point_config(point, BASE)
        init, _ = metampc.meta_init("cartpole", config, cache)
        out.append(comparable(metampc.run_cartpole(init, config["cartpole"])))
    return out


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """A local sweep to ``output``: its results, the file's lines and the cache it trained."""
    where = tmp_path_factory.mktemp("uninterrupted")
    out = where / "sweep.jsonl"
    results = sweep(SPACE, base=BASE, experiments=["cartpole"], cache_dir=where / "cache", output=out, max_workers=2)
    return results, complete_lines(out), where / "cache"


def keys_of(lines):
    return [json.loads(line)["key"] for line in lines]


def test_the_grid_and_its_keys():
    points = grid(SPACE)
    assert len(points) == 4 and points[1] == {"cartpole.adaptation.optimizer.lr": 1e-3, "cartpole.first_seed": 5}
    assert point_config(points[3], BASE)["cartpole"]["adaptation"]["optimizer"]["lr"] == 2e-3
    with pytest.raises(metampc.ConfigurationError, match="cartpole.adaptation.lr"):
        sweep({"cartpole.adaptation.lr": [1e-3]}, experiments=["cartpole"])
    with pytest.raises(ValueError, match="experiments"):
        sweep(SPACE, experiments=["pendulum"])


def test_the_module_and_the_function():
    import metampc.sweep as s

    assert s.sweep is metampc.run_sweep and callable(s.main)
    assert "run_sweep" in metampc.__all__ and "sweep" not in metampc.__all__


def test_local_sweep_equals_direct_calls(direct, uninterrupted):
    results, lines, cache = uninterrupted
    assert [r["point"] for r in results] == grid(SPACE)
    assert [comparable(r["results"]["cartpole"]) for r in results] == direct
    assert [json.loads(line)["point"] for line in lines] == grid(SPACE)
    assert [json.loads(line)["results"] for line in lines] == [r["results"] for r in results]
    # The two points of each learning rate share the data and MAML settings: trained once.
    assert len(list(cache.glob("cartpole-meta-*.safetensors"))) == 1


def warned(recwarn, text):
    return [str(w.message) for w in recwarn if issubclass(w.category, RuntimeWarning) and text in str(w.message)]


def test_a_killed_local_worker_is_replaced(direct, uninterrupted, tmp_path, recwarn):
    out = tmp_path / "sweep.jsonl"
    with Killer(out, "spawn_main", written=0) as killer:
        results = sweep(SPACE, base=BASE, experiments=["cartpole"], cache_dir=tmp_path / "cache", output=out, max_workers=2)
    assert killer.killed, "the sweep finished before a worker could be killed"
    assert warned(recwarn, "a worker died"), "the pool was not rebuilt"
    assert [comparable(r["results"]["cartpole"]) for r in results] == direct
    assert_whole_and_equal(out, direct, keys_of(uninterrupted[1]))


def test_a_worker_dying_too_often_names_its_point_and_leaves_whole_lines(direct, uninterrupted, tmp_path):
    out = tmp_path / "sweep.jsonl"
    with Killer(out, "spawn_main", written=0) as killer, pytest.raises(metampc.SolverError, match=r"max_failures=0"):
        sweep(SPACE, base=BASE, experiments=["cartpole"], cache_dir=tmp_path / "cache", output=out, max_failures=0)
    assert killer.killed
    # Every point that finished is in the file, whole; resuming runs the others.
    entries = [json.loads(line) for line in complete_lines(out)]
    assert 1 <= len(entries) < 4
    for e in entries:
        assert comparable(e["results"]["cartpole"]) == direct[grid(SPACE).index(e["point"])]
    sweep(SPACE, base=BASE, experiments=["cartpole"], cache_dir=tmp_path / "cache", output=out, resume=True)
    assert_whole_and_equal(out, direct, keys_of(uninterrupted[1]))


def test_resume_reads_the_finished_points_back(direct, uninterrupted, tmp_path):
    results, lines, cache = uninterrupted
    # Points 0 and 2 finished (0 marked, so that a rerun would show), point 1 was being
    # written when the sweep was killed.
    marked = json.loads(lines[0])
    marked["results"]["cartpole"]["edited"] = True
    out = tmp_path / "sweep.jsonl"
    out.write_text(json.dumps(marked) + "\n" + lines[2] + "\n" + lines[1][: len(lines[1]) // 2])
    resumed = sweep(SPACE, base=BASE, experiments=["cartpole"], cache_dir=cache, output=out, resume=True)
    assert resumed[0]["results"] == marked["results"] and resumed[2] == results[2]
    assert_whole_and_equal(out, direct, keys_of(lines), edited={0})
    assert [comparable(r["results"]["cartpole"]) for r in resumed[1::2]] == direct[1::2]


def test_resume_refuses_lines_of_another_sweep(uninterrupted, tmp_path):
    lines = uninterrupted[1]
    run = dict(base=BASE, experiments=["cartpole"], cache_dir=tmp_path / "cache")
    with pytest.raises(metampc.ConfigurationError, match="resume: needs output"):
        sweep(SPACE, resume=True, **run)
    for bad in (-1, 1.5, True):
        with pytest.raises(metampc.ConfigurationError, match="max_failures"):
            sweep(SPACE, max_failures=bad, **run)
    out = tmp_path / "sweep.jsonl"
    out.write_text(lines[0] + "\n" + lines[1] + "\n")
    # Another base: the stored points were computed under other settings.
    changed = {**run, "base": {**BASE, "cartpole.trials": 3}}
    with pytest.raises(metampc.ConfigurationError, match=r"line 1 .*'cartpole.first_seed': 1.*not one of this"):
        sweep(SPACE, output=out, resume=True, **changed)
    # The learning rate moved into the base leaves line 1 this grid's point (keys hash the full
    # configuration), but line 2's first seed, 5, is not in the grid.
    one = {**run, "base": {**BASE, "cartpole.adaptation.optimizer.lr": 1e-3}}
    with pytest.raises(metampc.ConfigurationError, match=r"line 2 .*'cartpole.first_seed': 5.*not one of this"):
        sweep({"cartpole.first_seed": [1]}, output=out, resume=True, **one)
    out.write_text("{not json\n" + lines[1] + "\n")
    with pytest.raises(metampc.ConfigurationError, match="line 1 .* not a sweep result"):
        sweep(SPACE, output=out, resume=True, **run)
    assert out.read_text() == "{not json\n" + lines[1] + "\n"  # a refusal leaves the file alone


def test_the_command_line(tmp_path):
    spec = tmp_path / "grid.toml"
    spec.write_text(
        'experiments = ["cartpole"]\n[base]\n'
        + "".join(f'"{k}" = {json.dumps(v)}\n' for k, v in BASE.items())
        + '[grid]\n"cartpole.first_seed" = [1, 5]\n'
    )
    out = tmp_path / "out.jsonl"
    command = [sys.executable, "-m", "metampc.sweep", str(spec), "--cache-dir", str(tmp_path / "cache"), "--output", str(out)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    first = out.read_text()
    assert [json.loads(line)["point"] for line in first.splitlines()] == [
        {"cartpole.first_seed": 1},
        {"cartpole.first_seed": 5},
    ]
    # Resumed with everything done: nothing runs, the file stays.
    done = subprocess.run(command + ["--resume", "--max-failures", "1"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert out.read_text() == first


@pytest.fixture(scope="module")
def ray_session():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_ray_sweep_equals_direct_calls(direct, ray_session, tmp_path):
    shared = sweep(SPACE, base=BASE, experiments=["cartpole"], backend="ray", cache_dir=tmp_path / "shared")
    assert [comparable(r["results"]["cartpole"]) for r in shared] == direct
    shipped = sweep(
        SPACE, base=BASE, experiments=["cartpole"], backend="ray", cache_dir=tmp_path / "driver", shared_cache=False
    )
    assert [comparable(r["results"]["cartpole"]) for r in shipped] == direct


def test_a_killed_ray_trial_is_run_again_and_resume_skips_finished_points(
    direct, uninterrupted, ray_session, tmp_path, recwarn
):
    results, lines, cache = uninterrupted
    marked = json.loads(lines[0])
    marked["results"]["cartpole"]["edited"] = True
    out = tmp_path / "sweep.jsonl"
    out.write_text(json.dumps(marked) + "\n")
    # A trial's actor is titled `ray::ImplicitFunc.train` while it runs the point (a finished
    # trial's actor drops the method name): only a running trial is killed.
    with Killer(out, "ray::ImplicitFunc.train", written=1, kill_all=True) as killer:
        resumed = sweep(
            SPACE, base=BASE, experiments=["cartpole"], backend="ray", cache_dir=cache, output=out, resume=True,
            max_failures=2,
        )
    assert killer.killed, "the sweep finished before a trial could be killed"
    assert warned(recwarn, "Tune runs it again"), "no trial was run again"
    assert resumed[0]["results"] == marked["results"]
    assert [comparable(r["results"]["cartpole"]) for r in resumed[1:]] == direct[1:]
    assert_whole_and_equal(out, direct, keys_of(lines), edited={0})
