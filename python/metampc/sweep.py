"""Sweeps over the study's settings, on this machine or on a Ray cluster.

A sweep is a grid over ``paper_config()`` keys in dotted form (any nested key, for example
``"quadrotor_stabilization.adaptation.optimizer.lr"`` or ``"cartpole.first_seed"``) on top of
``base`` overrides. Every point runs the chosen experiments with their meta-learned
initializations, which come from the content-addressed cache: points whose data and MAML
settings are equal share one training.

- ``backend="local"`` (default): a process pool on this machine, each worker with a rayon pool
  of its share of the cores. Workers that need the same initialization wait for the one that
  trains it (a lock file per training in the cache directory).
- ``backend="ray"``: Ray Tune, one trial per point, each trial reserving ``cpus_per_trial``
  cores and sizing its rayon pool to them. ``ray.init`` is yours to call (a laptop, or a cluster
  through ``address="auto"`` / ``RAY_ADDRESS``); if Ray is not initialized, the sweep does it
  with ``address``. With ``shared_cache=True`` (a directory every node sees) trials train
  through that cache; otherwise the driver trains each distinct initialization once and passes
  the cache files to the trials through the object store.

Results are one dict per point, in grid order: ``{"point": {...}, "results": {experiment: the
dict of run_cartpole / run_quadrotor / run_vanderpol}}``, and, with ``output``, one JSON line
each, with a ``"key"`` besides: the hash of the point's full configuration and experiments. The
numbers do not depend on the backend, the number of workers, retries or resuming (wall-clock
fields such as ``mean_step_us`` aside).

Long sweeps survive failures:

- ``output`` is written as the points finish, each line appended whole and synced, so a killed
  sweep leaves every finished point in the file; at the end the file is rewritten (atomically)
  in grid order.
- ``resume=True`` reads ``output`` back and runs only the points it lacks. Lines are matched to
  points by their key, so a line that is no point of this sweep (another grid, or a changed
  ``base``, experiment list or default) is refused rather than mixed in, and a truncated last
  line (a write cut short) is dropped and its point run again.
- A worker that dies (SIGKILL, the OOM killer) costs only its points: the local pool is rebuilt
  and Ray Tune restarts the trial, up to ``max_failures`` times per point.

Command line: ``python -m metampc.sweep grid.toml [--backend ray] [--ray-address auto]
[--resume] [--max-failures 3]``, where the TOML file has ``experiments = [...]``, a ``[base]``
table and a ``[grid]`` table of lists.

The function is ``metampc.sweep.sweep``, also ``metampc.run_sweep``.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import copy
import dataclasses
import hashlib
import itertools
import json
import multiprocessing
import os
import sys
import tempfile
import warnings
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import IO, Any, Callable, Iterable, Iterator, Mapping, Sequence

from metampc._metampc import experiment_init, study_experiments, training_key

# What each experiment needs (its initialization, which settings train it) is the Rust side's
# (`metampc_experiments::plan`); the sweep only asks.
EXPERIMENTS = tuple(study_experiments())


def grid(space: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """The points of a grid.

    Arguments:
        space: Dotted ``paper_config()`` keys to lists of values.

    Returns:
        Every combination of the values as ``{key: value}`` dicts, the last key varying
        fastest (an empty ``space`` gives one empty point).

    Raises:
        ConfigurationError: If a key is not a string or a value is not a list (or other
            non-string sequence).
    """
    from metampc import ConfigurationError

    if not isinstance(space, Mapping):
        raise ConfigurationError(f"grid: expected a dict of dotted keys to lists, got {type(space).__name__}")
    keys = list(space)
    for k in keys:
        if not isinstance(k, str):
            raise ConfigurationError(f"grid: keys must be dotted paper_config() keys (strings), got {k!r}")
        if isinstance(space[k], (str, bytes)) or not isinstance(space[k], Sequence):
            raise ConfigurationError(f"grid: {k!r} must map to a list of values, got {space[k]!r}")
    return [dict(zip(keys, values)) for values in itertools.product(*(space[k] for k in keys))]


def point_config(point: Mapping[str, Any], base: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The full configuration of one point.

    Arguments:
        point: Dotted keys to values, e.g. ``{"cartpole.trials": 10}``.
        base: Dotted keys set before ``point``'s. Default none.

    Returns:
        ``paper_config()`` with the keys of ``base``, then of ``point``, set.

    Raises:
        ConfigurationError: If a key is not in ``paper_config()`` (naming the known ones).
    """
    from metampc import ConfigurationError, paper_config

    config = paper_config()
    for key, value in list((base or {}).items()) + list(point.items()):
        node = config
        parts = key.split(".")
        for i, part in enumerate(parts):
            if not isinstance(node, dict) or part not in node:
                known = sorted(node) if isinstance(node, dict) else []
                where = ".".join(parts[: i + 1])
                raise ConfigurationError(f"unknown configuration key `{where}` (known: {known})")
            if i + 1 < len(parts):
                node = node[part]
        node[parts[-1]] = copy.deepcopy(value)
    return config


def run_point(
    point: Mapping[str, Any],
    base: Mapping[str, Any] | None,
    experiments: Sequence[str],
    cache_dir: str,
) -> dict[str, Any]:
    """One point of a sweep in this process: its initializations (from the cache, trained once
    under a lock file if missing) and its experiments.

    Arguments:
        point: Dotted keys to values.
        base: Dotted keys set before ``point``'s, or None.
        experiments: Names among ``EXPERIMENTS``.
        cache_dir: The cache directory.

    Returns:
        ``{"point": point, "results": {experiment: the run_* result dict}}``.

    Raises:
        ConfigurationError: If a key or value is invalid.
        MetampcIOError: If the cache cannot be read or written.
    """
    import metampc

    config = point_config(point, base)
    system_of = {e: experiment_init(e, config) for e in experiments}
    inits: dict[str, metampc.Mlp] = {}
    for system in system_of.values():
        if system not in inits:
            with _training_lock(cache_dir, system, config):
                inits[system], _ = metampc.meta_init(system, config, cache_dir)
    results = {e: metampc.run_experiment(e, inits[system_of[e]], config) for e in experiments}
    return {"point": dict(point), "results": results}


class _training_lock:
    """An exclusive lock per training (system, data and MAML settings) in the cache directory,
    so that workers needing the same initialization train it once."""

    def __init__(self, cache_dir: str, system: str, config: Mapping[str, Any]) -> None:
        Path(cache_dir).mkdir(parents=True, exist_ok=True)
        self.path = Path(cache_dir) / f".train-{system}-{training_key(system, config)}.lock"

    def __enter__(self) -> "_training_lock":
        self.file = open(self.path, "a+")
        if sys.platform != "win32":
            import fcntl

            fcntl.flock(self.file, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc: object) -> None:
        self.file.close()


@dataclasses.dataclass(frozen=True)
class _Plan:
    """What every backend runs: the points, the overrides under them, the experiments, the cache."""

    points: list[dict[str, Any]]
    base: Mapping[str, Any] | None
    experiments: Sequence[str]
    cache: str

    def run(self, index: int, cache: str | None = None) -> dict[str, Any]:
        return run_point(self.points[index], self.base, self.experiments, cache or self.cache)


def _plain(value: Any) -> Any:
    """``value`` as it reads back from JSON, so that fresh, Ray and resumed results are equal."""
    return json.loads(json.dumps(value))


def _key(point: Mapping[str, Any], base: Mapping[str, Any] | None, experiments: Sequence[str]) -> str:
    """A point's identity in ``output``: the hash of its full configuration (``paper_config()``
    under ``base`` and the point) and the experiments, so that resuming reuses a stored result
    only under the settings it was computed with."""
    from metampc import ConfigurationError

    try:
        text = json.dumps([point_config(point, base), list(experiments)], sort_keys=True)
    except (TypeError, ValueError) as e:
        raise ConfigurationError(f"output: point {dict(point)!r} cannot be written as JSON: {e}") from e
    return hashlib.sha256(text.encode()).hexdigest()


@contextlib.contextmanager
def _writing(path: Path) -> Iterator[None]:
    from metampc import MetampcIOError

    try:
        yield
    except OSError as e:
        raise MetampcIOError(f"output: cannot write {path}: {e}") from e


class _Output:
    """A sweep's JSON-lines file. Each finished point is appended as one line, flushed and
    synced, so a killed sweep leaves its finished points whole; the start and the end rewrite
    the file in grid order through a temporary file in the same directory and ``os.replace``,
    so it is never seen half-rewritten."""

    def __init__(self, path: Path, points: list[dict[str, Any]], keys: list[str]) -> None:
        self.path = path
        self.points = points
        self.keys = keys
        self.file: IO[str] | None = None

    def line(self, index: int, result: Mapping[str, Any]) -> str:
        return json.dumps({"point": result["point"], "results": result["results"], "key": self.keys[index]}) + "\n"

    def read(self) -> dict[int, dict[str, Any]]:
        """The points the file already holds, by grid index (for resume)."""
        from metampc import ConfigurationError, MetampcIOError

        try:
            lines = self.path.read_text().split("\n")
        except FileNotFoundError:
            return {}
        except OSError as e:
            raise MetampcIOError(f"output: cannot read {self.path}: {e}") from e
        if lines[-1] == "":
            lines.pop()
        indices: dict[str, list[int]] = {}
        for i, key in enumerate(self.keys):
            indices.setdefault(key, []).append(i)
        finished: dict[int, dict[str, Any]] = {}
        for n, text in enumerate(lines, 1):
            try:
                entry = json.loads(text)
                if not isinstance(entry, dict) or not isinstance(entry.get("results"), dict):
                    raise ValueError(text)
            except ValueError:
                if n == len(lines):  # a write cut short by a kill: the point runs again
                    break
                raise ConfigurationError(
                    f"output: line {n} of {self.path} is not a sweep result; resume into another file or without resume"
                ) from None
            stored = entry.get("key")
            if not isinstance(stored, str) or stored not in indices:
                raise ConfigurationError(
                    f"output: line {n} of {self.path} holds point {entry.get('point')!r}, which is not one of this "
                    "sweep's (its point, base, experiments or metampc's defaults differ); resume into another file "
                    "or without resume"
                )
            for i in indices[stored]:
                finished[i] = {"point": _plain(self.points[i]), "results": entry["results"]}
        return finished

    def start(self, results: Sequence[dict[str, Any] | None]) -> None:
        """Rewrites the file with the finished points and opens it to append the others."""
        self.rewrite(results)
        with _writing(self.path):
            self.file = open(self.path, "a")

    def append(self, index: int, result: Mapping[str, Any]) -> None:
        assert self.file is not None
        with _writing(self.path):
            self.file.write(self.line(index, result))
            self.file.flush()
            os.fsync(self.file.fileno())

    def close(self) -> None:
        file, self.file = self.file, None
        if file is not None:
            with _writing(self.path):
                file.close()

    def rewrite(self, results: Sequence[dict[str, Any] | None]) -> None:
        """Replaces the file by the points of ``results`` that are there, in grid order."""
        with _writing(self.path):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # open(..., "x"), not mkstemp: the file gets the usual permissions, not 0600.
            temp = self.path.parent / f".{self.path.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp"
            try:
                with open(temp, "x") as f:
                    for i, r in enumerate(results):
                        if r is not None:
                            f.write(self.line(i, r))
                    f.flush()
                    os.fsync(f.fileno())
                os.replace(temp, self.path)
            except BaseException:
                with contextlib.suppress(OSError):
                    os.unlink(temp)
                raise
            if sys.platform != "win32":  # the rename itself survives a crash once the directory is synced
                directory = os.open(self.path.parent, os.O_RDONLY)
                try:
                    os.fsync(directory)
                finally:
                    os.close(directory)


_STARTED: Any = None  # in a local worker: the pool's flags of the points that have started


def _start_worker(started: Any, threads: int) -> None:
    global _STARTED
    _STARTED = started
    os.environ["RAYON_NUM_THREADS"] = str(threads)


def _worker(plan: _Plan, index: int) -> dict[str, Any]:
    if _STARTED is not None:
        _STARTED[index] = 1
    return plan.run(index)


def sweep(
    space: Mapping[str, Sequence[Any]],
    *,
    base: Mapping[str, Any] | None = None,
    experiments: Sequence[str] = EXPERIMENTS,
    backend: str = "local",
    cache_dir: str | os.PathLike[str] = "results/cache",
    output: str | os.PathLike[str] | None = None,
    resume: bool = False,
    max_workers: int | None = None,
    max_failures: int = 3,
    address: str | None = None,
    cpus_per_trial: int = 1,
    shared_cache: bool = True,
) -> list[dict[str, Any]]:
    """Runs ``experiments`` at every point of ``grid(space)`` (see the module docs). Every key
    of every point is checked before anything runs. The results of a point do not depend on
    the backend, on how many run at once, on retries or on resuming.

    Arguments:
        space: Dotted ``paper_config()`` keys to lists of values (see ``grid``).
        base: Dotted keys set on every point before its own. Default none.
        experiments: Names among ``EXPERIMENTS``. Default all four.
        backend: ``"local"`` (a process pool here, the default) or ``"ray"`` (Ray Tune).
        cache_dir: The cache of datasets and initializations. Default ``results/cache``.
        output: Also write the results here as JSON lines, each point as soon as it finishes,
            all of them in grid order at the end. Default none.
        resume: Run only the points ``output`` does not hold yet (it needs ``output``; a
            missing file is an empty one); the others are read back from it. Default False.
        max_workers: Local backend: processes. Default one per core (at most one per point).
        max_failures: How many times a point is run again after its worker died (a killed
            process, the OOM killer): the local pool is rebuilt with the unfinished points, and
            Ray Tune restarts the trial (on Ray, after any error of the trial). Default 3.
        address: Ray backend: the cluster for ``ray.init`` when Ray is not initialized yet
            (``"auto"`` reads ``RAY_ADDRESS``). Default a local instance.
        cpus_per_trial: Ray backend: cores reserved per trial, the size of its rayon pool.
            Default 1.
        shared_cache: Ray backend: whether every node sees ``cache_dir``. If not, each
            distinct initialization is trained here once and shipped through the object
            store. Default True.

    Returns:
        One ``run_point`` result per point, in grid order, as read back from JSON.

    Raises:
        ConfigurationError: If an experiment, the backend, ``max_failures``, a key or a value
            is invalid, if ``resume`` is set without ``output``, or if ``output`` holds a line
            that is not a point of this sweep (naming it; a truncated last line is dropped).
        MetampcIOError: If the cache or ``output`` cannot be read or written.
        SolverError: A ``RuntimeError``: if a point's worker died more than ``max_failures``
            times, or a Ray trial failed that often (naming the point, the error attached).
    """
    from metampc import ConfigurationError, MetampcIOError, SolverError

    unknown = [e for e in experiments if e not in EXPERIMENTS]
    if unknown or not experiments:
        raise ConfigurationError(f"experiments: expected some of {list(EXPERIMENTS)}, got {list(experiments)}")
    if backend not in ("local", "ray"):
        raise ConfigurationError(f"backend: expected 'local' or 'ray', got {backend!r}")
    if isinstance(max_failures, bool) or not isinstance(max_failures, int) or max_failures < 0:
        raise ConfigurationError(f"max_failures: expected an int >= 0, got {max_failures!r}")
    if resume and output is None:
        raise ConfigurationError("resume: needs output, the file of the finished points")
    points = grid(space)
    for p in points:  # every key is checked before anything runs
        point_config(p, base)
    if output is not None and Path(output).is_dir():
        raise MetampcIOError(f"output: {output} is a directory, expected a file path")
    plan = _Plan(points, base, experiments, str(Path(cache_dir).resolve()))
    results: list[dict[str, Any] | None] = [None] * len(points)
    out = None
    if output is not None:
        out = _Output(Path(output), points, [_key(p, base, experiments) for p in points])
        if resume:
            for i, r in out.read().items():
                results[i] = r
        out.start(results)

    def done(index: int, result: Mapping[str, Any]) -> None:
        if results[index] is None:  # Ray hands a point over as it ends and again after the run
            results[index] = _plain(result)
            if out is not None:
                out.append(index, result)

    todo = [i for i, r in enumerate(results) if r is None]
    try:
        if todo and backend == "local":
            _local(plan, todo, max_workers, max_failures, done)
        elif todo:
            _ray(plan, todo, address, cpus_per_trial, shared_cache, max_failures, done)
    except BaseException:
        if out is not None:
            with contextlib.suppress(MetampcIOError):
                out.close()
        raise
    if out is not None:
        out.close()
    finished = [r for r in results if r is not None]
    if len(finished) != len(points):
        raise SolverError(f"sweep: no result for points {[points[i] for i, r in enumerate(results) if r is None]}")
    if out is not None:
        out.rewrite(finished)
    return finished


def _local(
    plan: _Plan,
    todo: list[int],
    max_workers: int | None,
    max_failures: int,
    done: Callable[[int, dict[str, Any]], None],
) -> None:
    """Runs the points ``todo`` on a process pool. A worker that dies breaks the whole pool
    (every unfinished future fails with BrokenProcessPool), so the pool is rebuilt for the
    unfinished points; a point counts a failure when it had started in that pool (the pool
    cannot tell which worker died), or, when none had, every unfinished point does, so that
    the retries stay bounded."""
    from metampc import SolverError

    cores = os.cpu_count() or 1
    # spawn, not fork: the parent may already run rayon threads.
    context = multiprocessing.get_context("spawn")
    failures = dict.fromkeys(todo, 0)
    while todo:
        workers = max(1, min(max_workers or cores, len(todo)))
        started = context.RawArray("b", len(plan.points))
        broken: list[int] = []
        death: BaseException | None = None
        with concurrent.futures.ProcessPoolExecutor(
            workers, mp_context=context, initializer=_start_worker, initargs=(started, max(1, cores // workers))
        ) as pool:
            futures = {pool.submit(_worker, plan, i): i for i in todo}
            try:
                for future in concurrent.futures.as_completed(futures):
                    error = future.exception()
                    if isinstance(error, BrokenProcessPool):
                        broken.append(futures[future])
                        death = error
                    else:
                        done(futures[future], future.result())
            except KeyboardInterrupt:
                _interrupt(pool)
                raise
            except BaseException:
                pool.shutdown(wait=True, cancel_futures=True)
                raise
        todo = sorted(broken)
        cut = [i for i in todo if started[i]] or todo
        for i in cut:
            failures[i] += 1
            if failures[i] > max_failures:
                raise SolverError(
                    f"sweep: point {plan.points[i]} was cut short by a dying worker {failures[i]} times "
                    f"(max_failures={max_failures})"
                ) from death
        if todo:
            warnings.warn(
                f"sweep: a worker died (cut short: {[plan.points[i] for i in cut]}); running the {len(todo)} "
                "unfinished points again in a new pool",
                RuntimeWarning,
                stacklevel=3,
            )


def _interrupt(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Ctrl-C in the parent: the points not started are dropped and the running ones get
    SIGINT, so that the pool's exit waits for workers that stop within a fraction of a second
    (their metampc calls raise KeyboardInterrupt; the caches only ever hold whole files)
    instead of for the ends of their points."""
    import signal

    for f in list(getattr(pool, "_pending_work_items", {}).values()):
        f.future.cancel()
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        if process.is_alive() and process.pid is not None:
            try:
                os.kill(process.pid, signal.SIGINT)
            except OSError:
                pass
    pool.shutdown(wait=True, cancel_futures=True)


def _cache_files(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in directory.iterdir() if p.is_file() and not p.name.startswith(".")}


def _ray(
    plan: _Plan,
    todo: list[int],
    address: str | None,
    cpus_per_trial: int,
    shared_cache: bool,
    max_failures: int,
    done: Callable[[int, dict[str, Any]], None],
) -> None:
    """Runs the points ``todo`` as Ray Tune trials; Tune restarts a failed trial (its actor
    killed, or an error) up to ``max_failures`` times."""
    import ray
    from ray import tune

    from metampc import SolverError

    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False)
    files_ref = None
    if not shared_cache:
        # Train each distinct initialization once, here, and ship the cache files.
        import metampc

        for i in todo:
            config = point_config(plan.points[i], plan.base)
            for system in sorted({experiment_init(e, config) for e in plan.experiments}):
                metampc.meta_init(system, config, plan.cache)
        files_ref = ray.put(_cache_files(Path(plan.cache)))

    def trial(tune_config: dict[str, Any]) -> dict[str, Any]:
        os.environ["RAYON_NUM_THREADS"] = str(cpus_per_trial)
        local_cache = None
        if files_ref is not None:
            local_cache = tempfile.mkdtemp(prefix="metampc-cache-")
            for name, data in ray.get(files_ref).items():
                (Path(local_cache) / name).write_bytes(data)
        return {"result": json.dumps(plan.run(tune_config["index"], local_cache))}

    class Report(tune.Callback):
        """In the driver: hands each finished trial's point to ``done`` as it comes, so that
        ``output`` grows during the run, and warns when Tune restarts a failed trial."""

        def __init__(self) -> None:
            self.error: BaseException | None = None

        def __reduce__(self) -> tuple[Any, ...]:
            # Tune pickles the run config for Tuner.restore, which a sweep does not use (resume
            # reads output instead), and the output file does not pickle: a plain Callback goes.
            return (tune.Callback, ())

        def on_trial_complete(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
            try:
                done(trial.config["index"], json.loads(trial.last_result["result"]))
            except BaseException as e:  # Tune may not pass it on: raised after the run
                self.error = e
                raise

        def on_trial_recover(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
            point = plan.points[trial.config["index"]]
            warnings.warn(f"sweep: the Ray trial of point {point} failed; Tune runs it again", RuntimeWarning)

    report = Report()
    tuner = tune.Tuner(
        tune.with_resources(trial, {"cpu": cpus_per_trial}),
        param_space={"index": tune.grid_search(todo)},
        run_config=tune.RunConfig(
            verbose=0, failure_config=tune.FailureConfig(max_failures=max_failures), callbacks=[report]
        ),
    )
    try:
        grid_results = tuner.fit()
    except Exception:
        if report.error is not None:
            raise report.error
        raise
    if report.error is not None:
        raise report.error
    for i in range(len(grid_results)):
        r = grid_results[i]
        if r.error is not None or r.config is None or r.metrics is None:
            point = plan.points[r.config["index"]] if r.config is not None else f"of trial {i}"
            raise SolverError(
                f"sweep: the Ray trial of point {point} failed (max_failures={max_failures}): {r.error}"
            ) from r.error
        done(r.config["index"], json.loads(r.metrics["result"]))


def _load_toml(path: str) -> dict[str, Any]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    with open(path, "rb") as f:
        return tomllib.load(f)


def main(argv: Iterable[str] | None = None) -> int:
    """The command line, ``python -m metampc.sweep grid.toml [--ray-address auto] [--resume]``.

    Arguments:
        argv: The arguments after the program name. Default ``sys.argv[1:]``.

    Returns:
        The exit status, 0.

    Raises:
        SystemExit: On a usage error (from argparse).
        ConfigurationError: If the grid file names an invalid key or value, or ``--resume``
            finds a line of the output that is not a point of this grid.
        MetampcIOError: If the cache or the output cannot be read or written.
        SolverError: If a point's worker died more than ``--max-failures`` times.
    """
    parser = argparse.ArgumentParser(prog="python -m metampc.sweep", description="Sweep the study's settings.")
    parser.add_argument("grid", help="TOML file: experiments = [...], [base] overrides, [grid] lists")
    parser.add_argument("--backend", choices=["local", "ray"], default=None, help="default: ray if --ray-address is given")
    parser.add_argument("--ray-address", default=None, help="an existing cluster ('auto' reads RAY_ADDRESS)")
    parser.add_argument("--cache-dir", default="results/cache")
    parser.add_argument("--output", default="results/sweep.jsonl")
    parser.add_argument("--resume", action="store_true", help="run only the points the output does not hold yet")
    parser.add_argument("--workers", type=int, default=None, help="local backend: processes")
    parser.add_argument("--max-failures", type=int, default=3, help="runs again of a point whose worker died (default 3)")
    parser.add_argument("--cpus-per-trial", type=int, default=1, help="ray backend: cores per trial")
    parser.add_argument("--no-shared-cache", action="store_true", help="ray backend: ship inits through the object store")
    args = parser.parse_args(list(argv) if argv is not None else None)
    spec = _load_toml(args.grid)
    backend = args.backend or ("ray" if args.ray_address else "local")
    results = sweep(
        spec.get("grid", {}),
        base=spec.get("base"),
        experiments=spec.get("experiments", list(EXPERIMENTS)),
        backend=backend,
        cache_dir=args.cache_dir,
        output=args.output,
        resume=args.resume,
        max_workers=args.workers,
        max_failures=args.max_failures,
        address=args.ray_address,
        cpus_per_trial=args.cpus_per_trial,
        shared_cache=not args.no_shared_cache,
    )
    print(f"{len(results)} points written to {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
