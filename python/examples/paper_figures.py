"""Regenerates the paper's figures from one ``paper`` run.

    python python/examples/paper_figures.py                  # run the study (cached), then plot
    python python/examples/paper_figures.py --from-json results/paper.json   # plot a finished run

Writes PNG files into ``results/figures``: Van der Pol states and phase portrait with the three
predictions, cart-pole state trajectories, quadrotor position errors (mean +- std) for
stabilization and tracking, tracking paths in the x-z plane for 10 trials, and one figure per
MCAP recording of the run (true and measured states, MPC predictions, inputs, step times).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import metampc  # noqa: E402
import metampc.plot  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--from-json", type=Path, help="plot this results file instead of running the study")
    parser.add_argument("--out", type=Path, default=Path("results/figures"), help="where the PNG files go")
    parser.add_argument("--cache-dir", type=Path, default=Path("results/cache"), help="meta-training cache")
    parser.add_argument("--record-dir", type=Path, default=Path("results/recordings"), help="MCAP recordings")
    args = parser.parse_args()

    started = time.perf_counter()
    if args.from_json:
        results = json.loads(args.from_json.read_text())
    else:
        results = metampc.run_paper(
            cache_dir=args.cache_dir, output="results/paper.json", record_dir=args.record_dir, progress=True
        )
        print(results["table"])
    written = metampc.plot.paper_figures(results, args.out)
    for experiment in ("cartpole", "quadrotor_stabilization", "quadrotor_tracking"):
        for controller in results[experiment]["controllers"]:
            recording = controller.get("recording")
            if recording and Path(recording).exists():
                name = f"recording_{Path(recording).stem}.png"
                metampc.plot.recording(recording).savefig(args.out / name, dpi=110)
                written.append(args.out / name)
    for path in written:
        print(f"wrote {path}")
    print(f"finished in {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
