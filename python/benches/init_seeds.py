"""How much a meta-learned init's closed-loop figures move with the seed of its meta-training.

The study meta-trains each init once, with `seed = 0` of its MAML settings (task batches,
support/query splits, the network's first weights). This script meta-trains the same init with
other seeds the project does not use, everything else the preset's, and runs the MetaMLP of the
preset's experiment from each, so that a difference between two inits (ours against the
authors' published ones, `compare_inits.py`) can be read against the spread of one recipe.

    .venv/bin/python python/benches/init_seeds.py [--preset authors] [--systems cartpole quadrotor_tracking] [--seeds 0 1 2 3]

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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preset", default="authors")
    parser.add_argument("--systems", nargs="+", default=["cartpole", "quadrotor_tracking"], choices=list(META))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3])
    parser.add_argument("--json", type=pathlib.Path, default=None)
    args = parser.parse_args()
    started = time.time()
    out: dict[str, Any] = {}
    for system in args.systems:
        print(f"\n{system} ({args.preset} preset): MetaMLP by the seed of its meta-training")
        rows = {}
        for seed in args.seeds:
            config = metampc.paper_config(args.preset)
            config[META[system]]["seed"] = seed
            mlp, info = metampc.meta_init(system, config)
            rows[seed] = {**closed_loop(system, mlp, config), "final_meta_loss": info["final_meta_loss"]}
            shown = ", ".join(f"{k} {v:.4f}" if isinstance(v, float) else f"{k} {v}" for k, v in rows[seed].items())
            print(f"   seed {seed}: {shown}", flush=True)
        key = "time" if system == "cartpole" else "mean"
        values = [r[key] for r in rows.values()]
        print(f"   {key}: mean {statistics.mean(values):.4f}, min {min(values):.4f}, max {max(values):.4f}")
        out[system] = rows
    print(f"\nfinished in {time.time() - started:.0f} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
