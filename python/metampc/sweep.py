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
each. The numbers do not depend on the backend or the number of workers (wall-clock fields such
as ``mean_step_us`` aside).

Command line: ``python -m metampc.sweep grid.toml [--backend ray] [--ray-address auto]``, where the
TOML file has ``experiments = [...]``, a ``[base]`` table and a ``[grid]`` table of lists.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import copy
import dataclasses
import hashlib
import itertools
import json
import multiprocessing
import os
import sys
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

EXPERIMENTS = ("vanderpol", "cartpole", "quadrotor_stabilization", "quadrotor_tracking")
_SYSTEM_OF = {
    "vanderpol": "vanderpol",
    "cartpole": "cartpole",
    "quadrotor_stabilization": "quadrotor",
    "quadrotor_tracking": "quadrotor",
}
_TRAINING_KEYS = {
    "vanderpol": ("vdp_data", "vdp_meta"),
    "cartpole": ("cartpole_data", "cartpole_meta"),
    "quadrotor": ("quadrotor_data", "quadrotor_meta"),
    "quadrotor_tracking": ("quadrotor_tracking_data", "quadrotor_tracking_meta"),
}


def _system(experiment: str, config: Mapping[str, Any]) -> str:
    """The initialization an experiment's MetaMLP starts from under ``config``."""
    if experiment == "quadrotor_tracking" and config.get("tracking_init") == "own":
        return "quadrotor_tracking"
    return _SYSTEM_OF[experiment]
_EXPERIMENT_KEY = {"vanderpol": "vdp"}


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
    inits: dict[str, metampc.Mlp] = {}
    for experiment in experiments:
        system = _system(experiment, config)
        if system not in inits:
            with _training_lock(cache_dir, system, config):
                inits[system], _ = metampc.meta_init(system, config, cache_dir)
    results: dict[str, Any] = {}
    for experiment in experiments:
        init = inits[_system(experiment, config)]
        settings = config[_EXPERIMENT_KEY.get(experiment, experiment)]
        if experiment == "vanderpol":
            results[experiment] = metampc.run_vanderpol(init, settings)
        elif experiment == "cartpole":
            results[experiment] = metampc.run_cartpole(init, settings)
        else:
            stabilize = experiment.endswith("stabilization")
            task = metampc.QuadrotorTask.STABILIZE if stabilize else metampc.QuadrotorTask.TRACK
            results[experiment] = metampc.run_quadrotor(task, init, settings)
    return {"point": dict(point), "results": results}


class _training_lock:
    """An exclusive lock per training (system, data and MAML settings) in the cache directory,
    so that workers needing the same initialization train it once."""

    def __init__(self, cache_dir: str, system: str, config: Mapping[str, Any]) -> None:
        data_key, meta_key = _TRAINING_KEYS[system]
        text = json.dumps([system, config[data_key], config[meta_key]], sort_keys=True)
        digest = hashlib.sha256(text.encode()).hexdigest()
        Path(cache_dir).mkdir(parents=True, exist_ok=True)
        self.path = Path(cache_dir) / f".train-{system}-{digest[:16]}.lock"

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


def _worker(plan: _Plan, index: int, threads: int) -> dict[str, Any]:
    os.environ["RAYON_NUM_THREADS"] = str(threads)
    return plan.run(index)


def sweep(
    space: Mapping[str, Sequence[Any]],
    *,
    base: Mapping[str, Any] | None = None,
    experiments: Sequence[str] = EXPERIMENTS,
    backend: str = "local",
    cache_dir: str | os.PathLike[str] = "results/cache",
    output: str | os.PathLike[str] | None = None,
    max_workers: int | None = None,
    address: str | None = None,
    cpus_per_trial: int = 1,
    shared_cache: bool = True,
) -> list[dict[str, Any]]:
    """Runs ``experiments`` at every point of ``grid(space)`` (see the module docs). Every key
    of every point is checked before anything runs. The results of a point do not depend on
    the backend or on how many run at once.

    Arguments:
        space: Dotted ``paper_config()`` keys to lists of values (see ``grid``).
        base: Dotted keys set on every point before its own. Default none.
        experiments: Names among ``EXPERIMENTS``. Default all four.
        backend: ``"local"`` (a process pool here, the default) or ``"ray"`` (Ray Tune).
        cache_dir: The cache of datasets and initializations. Default ``results/cache``.
        output: Also write the results here as JSON lines. Default none.
        max_workers: Local backend: processes. Default one per core (at most one per point).
        address: Ray backend: the cluster for ``ray.init`` when Ray is not initialized yet
            (``"auto"`` reads ``RAY_ADDRESS``). Default a local instance.
        cpus_per_trial: Ray backend: cores reserved per trial, the size of its rayon pool.
            Default 1.
        shared_cache: Ray backend: whether every node sees ``cache_dir``. If not, each
            distinct initialization is trained here once and shipped through the object
            store. Default True.

    Returns:
        One ``run_point`` result per point, in grid order.

    Raises:
        ConfigurationError: If an experiment, the backend, a key or a value is invalid.
        MetampcIOError: If the cache or ``output`` cannot be written.
        RuntimeError: If a Ray trial failed (its error attached).
    """
    from metampc import ConfigurationError, MetampcIOError

    unknown = [e for e in experiments if e not in EXPERIMENTS]
    if unknown or not experiments:
        raise ConfigurationError(f"experiments: expected some of {list(EXPERIMENTS)}, got {list(experiments)}")
    points = grid(space)
    for p in points:  # every key is checked before anything runs
        point_config(p, base)
    if output is not None and Path(output).is_dir():
        raise MetampcIOError(f"output: {output} is a directory, expected a file path")
    plan = _Plan(points, base, experiments, str(Path(cache_dir).resolve()))
    if backend == "local":
        results = _local(plan, max_workers)
    elif backend == "ray":
        results = _ray(plan, address, cpus_per_trial, shared_cache)
    else:
        raise ConfigurationError(f"backend: expected 'local' or 'ray', got {backend!r}")
    if output is not None:
        try:
            Path(output).parent.mkdir(parents=True, exist_ok=True)
            with open(output, "w") as f:
                for r in results:
                    f.write(json.dumps(r) + "\n")
        except OSError as e:
            raise MetampcIOError(f"output: cannot write {output}: {e}") from e
    return results


def _local(plan: _Plan, max_workers: int | None) -> list[dict[str, Any]]:
    cores = os.cpu_count() or 1
    workers = max(1, min(max_workers or cores, len(plan.points)))
    threads = max(1, cores // workers)
    # spawn, not fork: the parent may already run rayon threads.
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = [pool.submit(_worker, plan, i, threads) for i in range(len(plan.points))]
        try:
            return [f.result() for f in futures]
        except KeyboardInterrupt:
            _interrupt(pool)
            raise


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


def _ray(plan: _Plan, address: str | None, cpus_per_trial: int, shared_cache: bool) -> list[dict[str, Any]]:
    import ray
    from ray import tune

    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False)
    files_ref = None
    if not shared_cache:
        # Train each distinct initialization once, here, and ship the cache files.
        import metampc

        for p in plan.points:
            config = point_config(p, plan.base)
            for system in sorted({_system(e, config) for e in plan.experiments}):
                metampc.meta_init(system, config, plan.cache)
        files_ref = ray.put(_cache_files(Path(plan.cache)))

    def trial(tune_config: dict[str, Any]) -> dict[str, Any]:
        os.environ["RAYON_NUM_THREADS"] = str(cpus_per_trial)
        local_cache = None
        if files_ref is not None:
            import tempfile

            local_cache = tempfile.mkdtemp(prefix="metampc-cache-")
            for name, data in ray.get(files_ref).items():
                (Path(local_cache) / name).write_bytes(data)
        return {"result": json.dumps(plan.run(tune_config["index"], local_cache))}

    tuner = tune.Tuner(
        tune.with_resources(trial, {"cpu": cpus_per_trial}),
        param_space={"index": tune.grid_search(list(range(len(plan.points))))},
        run_config=tune.RunConfig(verbose=0),
    )
    grid_results = tuner.fit()
    by_index: dict[int, dict[str, Any]] = {}
    for i in range(len(grid_results)):
        r = grid_results[i]
        if r.error is not None or r.config is None or r.metrics is None:
            raise RuntimeError(f"sweep trial {i} failed: {r.error}")
        by_index[r.config["index"]] = json.loads(r.metrics["result"])
    return [by_index[i] for i in range(len(plan.points))]


def _load_toml(path: str) -> dict[str, Any]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    with open(path, "rb") as f:
        return tomllib.load(f)


def main(argv: Iterable[str] | None = None) -> int:
    """The command line, ``python -m metampc.sweep grid.toml [--ray-address auto]``.

    Arguments:
        argv: The arguments after the program name. Default ``sys.argv[1:]``.

    Returns:
        The exit status, 0.

    Raises:
        SystemExit: On a usage error (from argparse).
        ConfigurationError: If the grid file names an invalid key or value.
    """
    parser = argparse.ArgumentParser(prog="python -m metampc.sweep", description="Sweep the study's settings.")
    parser.add_argument("grid", help="TOML file: experiments = [...], [base] overrides, [grid] lists")
    parser.add_argument("--backend", choices=["local", "ray"], default=None, help="default: ray if --ray-address is given")
    parser.add_argument("--ray-address", default=None, help="an existing cluster ('auto' reads RAY_ADDRESS)")
    parser.add_argument("--cache-dir", default="results/cache")
    parser.add_argument("--output", default="results/sweep.jsonl")
    parser.add_argument("--workers", type=int, default=None, help="local backend: processes")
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
        max_workers=args.workers,
        address=args.ray_address,
        cpus_per_trial=args.cpus_per_trial,
        shared_cache=not args.no_shared_cache,
    )
    print(f"{len(results)} points written to {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
