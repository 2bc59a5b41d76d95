"""How the cost grows: the log-log figure of `cargo bench --bench scaling`, with fitted slopes.

Reads the medians criterion wrote for the group `scaling` (see `benches/scaling.rs`), fits the
slope of log(time) against log(horizon) or log(width) by least squares, prints them as a table
and draws three panels: the nominal and the MLP step against the horizon, the MLP step against
the network's width (one line per depth), and the fine-tune update against the width. A slope
of 1 is linear growth; the Riccati path must stay linear in the horizon.

    cargo bench --bench scaling
    .venv/bin/python python/benches/scaling.py [--criterion target/criterion] [--out docs/figures/scaling.png]
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys

HORIZONS = [10, 20, 40, 80, 160]
WIDTHS = [32, 64, 128, 256]
DEPTHS = [2, 3, 4]


def median_us(root: pathlib.Path, function: str, parameter: str) -> float:
    """The median of `scaling/function/parameter` in microseconds."""
    path = root / "scaling" / function / parameter / "new" / "estimates.json"
    try:
        estimates = json.loads(path.read_text())
    except FileNotFoundError:
        sys.exit(f"{path} is missing: run `cargo bench --bench scaling` first")
    return float(estimates["median"]["point_estimate"]) * 1e-3


def slope(xs: list[float], ys: list[float]) -> float:
    """The least-squares slope of log(y) against log(x)."""
    lx, ly = [math.log(x) for x in xs], [math.log(y) for y in ys]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / sum((a - mx) ** 2 for a in lx)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--criterion", type=pathlib.Path, default=pathlib.Path("target/criterion"))
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("results/figures/scaling.png"))
    args = parser.parse_args()
    curves: dict[str, tuple[list[int], list[float]]] = {}
    for function in ("nominal_step", "mlp_step"):
        curves[f"{function} vs N"] = (HORIZONS, [median_us(args.criterion, function, str(n)) for n in HORIZONS])
    for function in ("mlp_step_width", "finetune_update"):
        for depth in DEPTHS:
            times = [median_us(args.criterion, function, f"w{w}_d{depth}") for w in WIDTHS]
            curves[f"{function} vs width, depth {depth}"] = (WIDTHS, times)
    print("| curve | times (us) | log-log slope |")
    print("|---|---|---|")
    for name, (xs, ys) in curves.items():
        values = ", ".join(f"{x}: {y:.0f}" for x, y in zip(xs, ys))
        print(f"| {name} | {values} | {slope([float(x) for x in xs], ys):.2f} |")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    panels = [
        (axes[0], "nominal_step vs N", "mlp_step vs N", "horizon N", "control step (us)"),
        (axes[1], "mlp_step_width", None, "hidden width (N = 20)", "MLP control step (us)"),
        (axes[2], "finetune_update", None, "hidden width", "fine-tune update, 20 Adam steps (us)"),
    ]
    for ax, first, second, xlabel, ylabel in panels:
        names = [first, second] if second else [n for n in curves if n.startswith(first + " ")]
        for name in names:
            xs, ys = curves[name]
            label = name.replace(" vs N", "").replace(first + " vs width, ", "")
            ax.loglog(xs, ys, "o-", label=f"{label} (slope {slope([float(x) for x in xs], ys):.2f})")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.set_xticks(xs, [str(x) for x in xs])
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("metampc: cost against problem size (one thread, criterion medians)")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"figure written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
