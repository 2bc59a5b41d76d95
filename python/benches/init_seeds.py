"""How much a meta-learned init's closed-loop figures move with the seeds of its training.

The study meta-trains each init once, with `seed = 0` of its MAML settings (task batches,
support/query splits, the network's first weights) and of its data collection (the episodes'
initial states, which decide which episodes of the heavy tasks fall). This script trains the
same init with other seeds the project does not use, everything else the preset's, and runs
the MetaMLP of the preset's experiment from each, so that a difference between two inits (ours
against the authors' published ones, `compare_inits.py`) can be read against the spread of one
recipe. Every pair of a MAML seed and a data seed is one init.

    .venv/bin/python python/benches/init_seeds.py [--preset authors] [--systems cartpole quadrotor_tracking] [--seeds 0 1 2 3] [--data-seeds 0] [--set cartpole_meta.iterations=20000]

`--set PATH=VALUE` (repeatable; VALUE read as JSON) changes one setting of the preset for every
init, so that one factor of the recipe can be varied against the seed spread. `--ratios LO HI`
trains the cart-pole init on ten tasks at `linspace(LO, HI, 10)` times the nominal instead of
the paper's 0.75-2.0 (the authors' `DataCollection_Meta.py` keeps a 1.0-2.0 grid commented
out); those inits are cached under `cartpole_ratios_LO_HI`.

Each init is cached in ``results/cache`` under its own key, so re-runs only run the trials.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys
import time
from typing import Any

import metampc
from compare_inits import closed_loop  # the same MetaMLP run, beside this script

META = {"cartpole": "cartpole_meta", "quadrotor": "quadrotor_meta", "quadrotor_tracking": "quadrotor_tracking_meta"}
DATA = {"cartpole": "cartpole_data", "quadrotor": "quadrotor_data", "quadrotor_tracking": "quadrotor_tracking_data"}


def override(config: dict[str, Any], setting: str) -> None:
    """Sets `PATH=VALUE` (a dotted path into the preset, VALUE as JSON) in `config`."""
    path, sep, value = setting.partition("=")
    keys = path.split(".")
    node = config
    for key in keys[:-1]:
        if not sep or not isinstance(node, dict) or key not in node:
            raise SystemExit(f"--set {setting}: expected PATH=VALUE with PATH a setting of the preset")
        node = node[key]
    if not sep or not isinstance(node, dict) or keys[-1] not in node:
        raise SystemExit(f"--set {setting}: expected PATH=VALUE with PATH a setting of the preset")
    node[keys[-1]] = json.loads(value)


def cartpole_on_ratios(config: dict[str, Any], low: float, high: float) -> tuple[metampc.Mlp, dict[str, Any]]:
    """The cart-pole init of `config`, its data collected on the ratios `linspace(low, high, 10)`."""
    paper_grid = metampc.cartpole_tasks()  # its first task is 0.75 times the nominal
    nominal = {k: v / 0.75 for k, v in paper_grid[0].items() if k != "gravity"}
    ratios = [low + (high - low) * i / 9 for i in range(10)]
    tasks = [{**paper_grid[0], **{k: v * r for k, v in nominal.items()}} for r in ratios]
    data = metampc.collect_cartpole_dataset(config["cartpole_data"], tasks)
    return metampc.meta_train(f"cartpole_ratios_{low:g}_{high:g}", data, config["cartpole_meta"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preset", default="authors")
    parser.add_argument("--systems", nargs="+", default=["cartpole", "quadrotor_tracking"], choices=list(META))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3], help="MAML seeds")
    parser.add_argument("--data-seeds", nargs="+", type=int, default=[0], help="data-collection seeds")
    parser.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="a setting of the preset")
    parser.add_argument("--ratios", nargs=2, type=float, default=None, metavar=("LO", "HI"),
                        help="cart-pole only: the task grid's range of ratios to the nominal")
    parser.add_argument("--json", type=pathlib.Path, default=None)
    args = parser.parse_args()
    if args.ratios is not None and args.systems != ["cartpole"]:
        raise SystemExit("--ratios applies to the cart-pole only: pass --systems cartpole")
    started = time.time()
    out: dict[str, Any] = {}
    for system in args.systems:
        print(f"\n{system} ({args.preset} preset): MetaMLP by the seed of its meta-training")
        rows: dict[str, Any] = {}
        for data_seed in args.data_seeds:
            for seed in args.seeds:
                config = metampc.paper_config(args.preset)
                for setting in args.set:
                    override(config, setting)
                config[META[system]]["seed"] = seed
                config[DATA[system]]["seed"] = data_seed
                if args.ratios is None:
                    mlp, info = metampc.meta_init(system, config)
                else:
                    mlp, info = cartpole_on_ratios(config, *args.ratios)
                row = {**closed_loop(system, mlp, config), "final_meta_loss": info["final_meta_loss"]}
                rows[f"data {data_seed}, maml {seed}"] = row
                shown = ", ".join(f"{k} {v:.4f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items())
                print(f"   data seed {data_seed}, MAML seed {seed}: {shown}", flush=True)
        key = "time" if system == "cartpole" else "mean"
        values = [r[key] for r in rows.values()]
        print(
            f"   {key} over {len(values)} inits: mean {statistics.mean(values):.4f}, "
            f"median {statistics.median(values):.4f}, min {min(values):.4f}, max {max(values):.4f}"
        )
        out[system] = rows
    print(f"\nfinished in {time.time() - started:.0f} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
