"""Sweeps: a 4-point grid on a reduced cart-pole study gives, on the local process pool and on a
real local Ray instance (shared cache, and inits shipped through the object store), results
bitwise equal to direct run_* calls with the same configs (wall-clock fields aside)."""

import json
import subprocess
import sys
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


@pytest.fixture(scope="module")
def direct(tmp_path_factory):
    cache = tmp_path_factory.mktemp("direct-cache")
    out = []
    for point in grid(SPACE):
        config = point_config(point, BASE)
        init, _ = metampc.meta_init("cartpole", config, cache)
        out.append(comparable(metampc.run_cartpole(init, config["cartpole"])))
    return out


def test_the_grid_and_its_keys():
    points = grid(SPACE)
    assert len(points) == 4 and points[1] == {"cartpole.adaptation.optimizer.lr": 1e-3, "cartpole.first_seed": 5}
    assert point_config(points[3], BASE)["cartpole"]["adaptation"]["optimizer"]["lr"] == 2e-3
    with pytest.raises(metampc.ConfigurationError, match="cartpole.adaptation.lr"):
        sweep({"cartpole.adaptation.lr": [1e-3]}, experiments=["cartpole"])
    with pytest.raises(ValueError, match="experiments"):
        sweep(SPACE, experiments=["pendulum"])


def test_local_sweep_equals_direct_calls(direct, tmp_path):
    out = tmp_path / "sweep.jsonl"
    results = sweep(SPACE, base=BASE, experiments=["cartpole"], cache_dir=tmp_path / "cache", output=out, max_workers=2)
    assert [r["point"] for r in results] == grid(SPACE)
    assert [comparable(r["results"]["cartpole"]) for r in results] == direct
    lines = out.read_text().splitlines()
    assert [json.loads(line)["point"] for line in lines] == grid(SPACE)
    # The two points of each learning rate share the data and MAML settings: trained once.
    assert len(list((tmp_path / "cache").glob("cartpole-meta-*.safetensors"))) == 1


def test_ray_sweep_equals_direct_calls(direct, tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        shared = sweep(SPACE, base=BASE, experiments=["cartpole"], backend="ray", cache_dir=tmp_path / "shared")
        assert [comparable(r["results"]["cartpole"]) for r in shared] == direct
        shipped = sweep(
            SPACE, base=BASE, experiments=["cartpole"], backend="ray", cache_dir=tmp_path / "driver", shared_cache=False
        )
        assert [comparable(r["results"]["cartpole"]) for r in shipped] == direct
    finally:
        ray.shutdown()


def test_the_command_line(tmp_path):
    spec = tmp_path / "grid.toml"
    spec.write_text(
        'experiments = ["cartpole"]\n[base]\n'
        + "".join(f'"{k}" = {json.dumps(v)}\n' for k, v in BASE.items())
        + '[grid]\n"cartpole.first_seed" = [1, 5]\n'
    )
    out = tmp_path / "out.jsonl"
    done = subprocess.run(
        [sys.executable, "-m", "metampc.sweep", str(spec), "--cache-dir", str(tmp_path / "cache"), "--output", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert [json.loads(line)["point"] for line in out.read_text().splitlines()] == [
        {"cartpole.first_seed": 1},
        {"cartpole.first_seed": 5},
    ]
