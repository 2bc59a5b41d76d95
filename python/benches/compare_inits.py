"""The authors' published meta-learned initializations beside ours, measured directly.

For each system (cart-pole, quadrotor stabilization, quadrotor tracking) it loads the authors'
``.pth`` init from a local clone of yu-mei/MetaResidual-MPC (``--authors-repo``; nothing of it
is committed here) and ours (``metampc.meta_init``, cached), and reports

- the residual prediction error (MSE of the residual accelerations) on held-out tasks of the
  family (parameters drawn off the training grid, data collected by the preset's nominal MPC):
  before any update, and after one online update (the first ``K`` samples of each episode,
  ``E`` Adam steps at lr 1e-3, as online), measured on the rest of the episode. The quadrotor
  families share held-out flights to the hover point (``collect_quadrotor_dataset`` flies to
  the robot's own reference; the tracking inits' four training targets are not drawn), so for
  the tracking inits this error is a check of the same dynamics, not of their task grid;
- the closed-loop figures of the MetaMLP started from each init in the preset's experiment.

    .venv/bin/python python/benches/compare_inits.py --authors-repo /path/to/MetaResidual-MPC [--preset authors]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
from typing import Any

import numpy as np

import metampc

AUTHORS_INITS = {
    "cartpole": "Cartpole/MetaLearning/maml_cartpole_meta_init_3_64.pth",
    "quadrotor": "Quadrotor_2D_Stabilization/MetaLearning/maml_quadrotor_meta_init_3_64.pth",
    "quadrotor_tracking": "Quadrotor_2D_Tracking/MetaLearning/maml_quadrotor_meta_init_3_64.pth",
}


def held_out(system: str, config: dict[str, Any], tasks: int, seed: int) -> Any:
    """Data of `tasks` parameter sets drawn uniformly over the family (not the grid)."""
    family = "cartpole_data" if system == "cartpole" else ("quadrotor_data" if system == "quadrotor" else "quadrotor_tracking_data")
    data_cfg = dict(config[family], seed=seed + 1000, episodes_per_task=2)
    if system == "cartpole":
        return metampc.collect_cartpole_dataset(data_cfg, metampc.cartpole_tasks(tasks, seed))
    data_cfg.pop("end_beyond", None)
    data_cfg = {k: v for k, v in data_cfg.items() if k in config["quadrotor_data"]}
    return metampc.collect_quadrotor_dataset(data_cfg, metampc.quadrotor_tasks(tasks, seed))


def prediction_errors(mlp: metampc.Mlp, data: Any, k: int, epochs: int, episodes: int) -> tuple[float, float]:
    """Mean over tasks and episodes: MSE before any update, and after one update on the first
    `k` samples of the episode, both on the episode's remaining samples."""
    before, after = [], []
    for i in range(len(data)):
        x, y = data.task(i)
        x, y = np.asarray(x), np.asarray(y)
        for chunk in np.array_split(np.arange(len(x)), episodes):
            if len(chunk) <= 2 * k:
                continue
            support, query = chunk[:k], chunk[k:]
            before.append(mlp.loss(x[query], y[query]))
            tuned = mlp.copy()
            tuned.fit(metampc.Adam(lr=1e-3), x[support], y[support], epochs)
            after.append(tuned.loss(x[query], y[query]))
    return float(np.mean(before)), float(np.mean(after))


def closed_loop(system: str, mlp: metampc.Mlp, config: dict[str, Any]) -> dict[str, Any]:
    """The MetaMLP's figures in the preset's experiment, started from `mlp`."""
    if system == "cartpole":
        cfg = dict(config["cartpole"], controllers=[{"variant": "meta_mlp", "every_step": False}])
        r = metampc.run_cartpole(mlp, cfg)["controllers"][0]
        return {"success": r["success_rate"], "time": r["time_to_stabilize"]["mean"]}
    experiment = "quadrotor_stabilization" if system == "quadrotor" else "quadrotor_tracking"
    task = metampc.QuadrotorTask.STABILIZE if system == "quadrotor" else metampc.QuadrotorTask.TRACK
    cfg = dict(config[experiment], controllers=[{"variant": "meta_mlp", "every_step": False}])
    r = metampc.run_quadrotor(task, mlp, cfg)["controllers"][0]
    return {"mean": r["mean_position_error"]["mean"], "median": r["median_position_error"], "crashes": r["crashes"],
            "early": r["early_error"]["mean"], "late": r["late_error"]["mean"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--authors-repo", type=pathlib.Path, required=True)
    parser.add_argument("--preset", default="default")
    parser.add_argument("--tasks", type=int, default=8, help="held-out tasks per family")
    parser.add_argument("--json", type=pathlib.Path, default=None)
    args = parser.parse_args()
    started = time.time()
    config = metampc.paper_config(args.preset)
    out: dict[str, Any] = {}
    for system, rel in AUTHORS_INITS.items():
        path = args.authors_repo / rel
        if not path.exists():
            raise SystemExit(f"missing {path}: is --authors-repo a clone of yu-mei/MetaResidual-MPC?")
        theirs = metampc.load_torch(path)
        ours, _ = metampc.meta_init(system, config)
        inits = {"authors'": theirs, "ours": ours}
        if system == "quadrotor_tracking":
            inits["ours (stabilization)"], _ = metampc.meta_init("quadrotor", config)
        meta = config["cartpole_meta" if system == "cartpole" else ("quadrotor_meta" if system == "quadrotor" else "quadrotor_tracking_meta")]
        exp = config["cartpole" if system == "cartpole" else "quadrotor_stabilization"]
        k, epochs = exp["adaptation"]["batch_size"], exp["adaptation"]["epochs"]
        data = held_out(system, config, args.tasks, seed=7)
        print(f"\n{system}: held-out tasks {len(data)}, K = {k}, E = {epochs} (meta K = {meta['k']})")
        out[system] = {}
        for name, mlp in inits.items():
            before, after = prediction_errors(mlp, data, k, epochs, episodes=2)
            figures = closed_loop(system, mlp, config)
            out[system][name] = {"mse_before": before, "mse_after": after, **figures}
            shown = ", ".join(f"{key} {value:.4f}" if isinstance(value, float) else f"{key} {value}" for key, value in figures.items())
            print(f"   {name:<22} residual MSE before {before:9.4f}, after one update {after:9.4f}; MetaMLP closed loop: {shown}")
    print(f"\nfinished in {time.time() - started:.0f} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
