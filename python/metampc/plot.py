"""The paper's figures from metampc results and MCAP recordings (matplotlib).

Each function takes the dict of one experiment (a value of ``run_paper()``, of the JSON the
``paper`` example writes, or of ``run_cartpole()`` and friends) and returns a matplotlib
``Figure``; ``paper_figures`` writes them all as PNG files::

    import json, metampc.plot
    results = json.load(open("results/paper.json"))
    metampc.plot.paper_figures(results, "results/figures")

matplotlib is imported when a figure is made (``pip install matplotlib``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from metampc._metampc import read_recording

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

Results = Mapping[str, Any]

_NAMES = {"nominal": "Nominal", "mlp": "MLP", "meta_mlp": "MetaMLP"}
_COLORS = {"nominal": "tab:gray", "mlp": "tab:blue", "meta_mlp": "tab:red"}


def _name(label: str) -> str:
    base, _, rest = label.partition(" ")
    return _NAMES.get(base, base) + (f" {rest}" if rest else "")


def _color(label: str) -> str:
    return _COLORS.get(label.partition(" ")[0], "tab:green")


def _style(label: str) -> str:
    return "--" if "every step" in label else "-"


def _mean_std(value: Mapping[str, Any] | None, digits: int) -> str:
    """``mean +- std`` of a result entry, or ``n/a`` where there were no values (JSON null)."""
    if not value or value.get("mean") is None:
        return "n/a"
    std = value.get("std")
    return f"{value['mean']:.{digits}f} $\\pm$ {0.0 if std is None else std:.{digits}f}"


def _figure(rows: int, cols: int, size: tuple[float, float]) -> tuple[Figure, np.ndarray]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).reshape(rows, cols)
    return fig, axes


def vanderpol(result: Results) -> Figure:
    """Experiment 1: the true states over time with each model's 1 s predictions (top), and
    the phase portrait (bottom), for the first trial; RMSE mean +- std in the legend.

    Arguments:
        result: ``run_vanderpol``'s result, or ``run_paper(...)["vanderpol"]``.

    Returns:
        The matplotlib figure.

    Raises:
        KeyError: If ``result`` lacks a field of the experiment's result dict.
    """
    truth = np.asarray(result["example_truth"])
    variants = result["variants"]
    fig, axes = _figure(2, 2, (11, 7))
    ax_x1, ax_x2, ax_phase = axes[0, 0], axes[0, 1], axes[1, 0]
    for ax, i, name in ((ax_x1, 1, "$x_1$"), (ax_x2, 2, "$x_2$")):
        ax.plot(truth[:, 0], truth[:, i], color="black", lw=1.5, label="true system")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(name)
    ax_phase.plot(truth[:, 1], truth[:, 2], color="black", lw=1.5, label="true system")
    dt = float(result["config"]["dt"])
    for v in variants:
        label = v["variant"]
        rmse = v["rmse"]
        legend = f"{_name(label)} (RMSE {_mean_std(rmse, 4)})"
        for j, seg in enumerate(v["example_segments"]):
            states = np.asarray(seg["states"])
            t = float(seg["t0"]) + dt * np.arange(len(states))
            kwargs: dict[str, Any] = {"color": _color(label), "lw": 1.0, "alpha": 0.9}
            if j == 0:
                kwargs["label"] = legend
            ax_x1.plot(t, states[:, 0], **kwargs)
            ax_x2.plot(t, states[:, 1], **kwargs)
            ax_phase.plot(states[:, 0], states[:, 1], **kwargs)
    ax_phase.set_xlabel("$x_1$")
    ax_phase.set_ylabel("$x_2$")
    ax_phase.set_title("phase portrait")
    ax_x1.legend(fontsize=8, loc="upper right")
    ax = axes[1, 1]
    labels = [_name(v["variant"]) for v in variants]
    means = [v["rmse"]["mean"] for v in variants]
    stds = [v["rmse"]["std"] for v in variants]
    ax.bar(labels, means, yerr=stds, color=[_color(v["variant"]) for v in variants], capsize=4)
    ax.set_ylabel("prediction RMSE")
    ax.set_title(f"{result['config']['trials']} trials")
    fig.suptitle("Van der Pol: predictions over the next 1 s after each adaptation")
    return fig


def cartpole(result: Results) -> Figure:
    """Experiment 2: the state trajectories of the first trial under each controller, with the
    success rate and time to stabilize in the legend.

    Arguments:
        result: ``run_cartpole``'s result, or ``run_paper(...)["cartpole"]``.

    Returns:
        The matplotlib figure.

    Raises:
        KeyError: If ``result`` lacks a field of the experiment's result dict.
    """
    dt = float(result["control_period"])
    fig, axes = _figure(2, 2, (11, 7))
    names = ["cart position p (m)", "cart velocity p' (m/s)", "pole angle $\\theta$ (rad)", "pole rate $\\theta'$ (rad/s)"]
    for c in result["controllers"]:
        states = np.asarray(c["example_states"])
        if states.size == 0:
            continue
        t = dt * np.arange(len(states))
        tts = c["time_to_stabilize"]
        label = f"{_name(c['controller'])}: {100 * c['success_rate']:.0f}%, {_mean_std(tts, 2)} s"
        for i, ax in enumerate(axes.flat):
            ax.plot(t, states[:, i], color=_color(c["controller"]), ls=_style(c["controller"]), lw=1.2, label=label)
    for i, ax in enumerate(axes.flat):
        ax.axhline(0.0, color="black", lw=0.5)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(names[i])
    axes[0, 0].legend(fontsize=8)
    trials = result["config"]["trials"]
    fig.suptitle(f"Cart-pole stabilization (first trial; success rate and time to stabilize over {trials} trials)")
    return fig


def quadrotor_errors(result: Results) -> Figure:
    """Experiment 3 or 4: the x-z position error over time, mean +- std over the trials (a
    crashed trial's error is held at its last value, and its crash is named in the legend).

    Arguments:
        result: ``run_quadrotor``'s result (either task).

    Returns:
        The matplotlib figure.

    Raises:
        KeyError: If ``result`` lacks a field of the experiment's result dict.
    """
    dt = float(result["control_period"])
    fig, axes = _figure(1, 1, (9, 5))
    ax = axes[0, 0]
    top = 0.0
    for c in result["controllers"]:
        mean = np.asarray(c["error_curve_mean"], dtype=float)
        std = np.nan_to_num(np.asarray(c["error_curve_std"], dtype=float))
        t = dt * np.arange(len(mean))
        ended = sum(1 for trial in c["trials"] if trial.get("ended_early"))
        label = f"{_name(c['controller'])} (mean {_mean_std(c['mean_position_error'], 4)} m)"
        if ended:
            label += f", {ended} crash{'es' if ended > 1 else ''}"
        color = _color(c["controller"])
        ax.plot(t, mean, color=color, ls=_style(c["controller"]), lw=1.5, label=label)
        ax.fill_between(t, np.maximum(mean - std, 0.0), mean + std, color=color, alpha=0.2)
        if len(mean):
            top = max(top, float(mean[0] + std[0]))
    ax.set_ylim(0.0, 1.15 * top if top > 0 else None)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("position error (m)")
    ax.legend(fontsize=9)
    task = "circle tracking" if "tracking" in str(result.get("system", "")) else "stabilization"
    ax.set_title(f"Quadrotor {task}: position error, mean $\\pm$ std over {result['config']['trials']} trials")
    return fig


def tracking(result: Results, trials: int = 10) -> Figure:
    """Experiment 4: the x-z paths of the first trials under each controller, with the
    reference circle.

    Arguments:
        result: ``run_quadrotor(QuadrotorTask.TRACK, ...)``'s result.
        trials: How many trials to draw (at most those recorded). Default 10.

    Returns:
        The matplotlib figure.

    Raises:
        KeyError: If ``result`` lacks a field of the experiment's result dict.
    """
    controllers = result["controllers"]
    fig, axes = _figure(1, len(controllers), (4.5 * len(controllers), 4.8))
    w = np.linspace(0.0, 2.0 * np.pi, 400)
    for ax, c in zip(axes.flat, controllers):
        ax.plot(0.5 * np.cos(w), 1.0 + 0.5 * np.sin(w), color="black", lw=1.0, ls=":", label="reference")
        for k, path in enumerate(c["example_positions"][:trials]):
            p = np.asarray(path)
            ax.plot(p[:, 0], p[:, 1], color=_color(c["controller"]), lw=0.8, alpha=0.7, label="trials" if k == 0 else None)
        err = c["mean_position_error"]
        ax.set_title(f"{_name(c['controller'])}: {_mean_std(err, 4)} m")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        ax.set_aspect("equal")
        ax.set_xlim(-0.9, 0.9)
        ax.set_ylim(0.3, 1.7)
    axes.flat[0].legend(fontsize=8, loc="lower right")
    fig.suptitle("Quadrotor circle tracking in the x-z plane")
    return fig


def recording(path: str | os.PathLike[str], predictions: int = 6, shooting_dt: float = 0.05) -> Figure:
    """One recorded closed-loop run (MCAP): true and measured states with some of the MPC's
    predicted trajectories overlaid, the applied inputs, and the step times.

    Arguments:
        path: A recording of ``run_paper(record_dir=...)``.
        predictions: How many predicted trajectories to overlay, evenly spaced. Default 6.
        shooting_dt: The shooting interval of the predictions (s). Default 0.05, the paper's.

    Returns:
        The matplotlib figure.

    Raises:
        MetampcIOError: If the file cannot be read.
        ValueError: If it holds no ``/plant/state`` messages.
    """
    rec = read_recording(path)
    state = rec.get("/plant/state", [])
    if not state:
        raise ValueError(f"{path}: no /plant/state messages")
    t = np.array([m["t"] for m in state])
    x = np.array([m["x"] for m in state])
    measured = rec.get("/plant/measurement", [])
    n = x.shape[1]
    fig, axes = _figure(n + 2, 1, (9, 1.7 * (n + 2)))
    pred = rec.get("/mpc/prediction", [])
    chosen = pred[:: max(1, len(pred) // max(predictions, 1))][:predictions] if pred else []
    for i in range(n):
        ax: Axes = axes[i, 0]
        ax.plot(t, x[:, i], color="black", lw=1.2, label="true")
        if measured:
            ax.plot([m["t"] for m in measured], [m["x"][i] for m in measured], color="tab:orange", lw=0.6, alpha=0.7, label="measured")
        for j, p in enumerate(chosen):
            s = np.asarray(p["states"])
            ts = p["t"] + shooting_dt * np.arange(len(s))
            ax.plot(ts, s[:, i], color="tab:red", lw=0.8, alpha=0.8, label="MPC prediction" if j == 0 else None)
        ax.set_ylabel(f"$x_{i + 1}$")
    axes[0, 0].legend(fontsize=7, loc="upper right")
    control = rec.get("/control", [])
    ax = axes[n, 0]
    if control:
        u = np.array([m["u"] for m in control])
        ax.step([m["t"] for m in control], u, where="post", lw=1.0)
    ax.set_ylabel("u")
    status = rec.get("/mpc/status", [])
    ax = axes[n + 1, 0]
    if status:
        ax.plot([m["t"] for m in status], [m["total_us"] for m in status], lw=0.8, label="control step")
        ax.plot([m["t"] for m in status], [m["qp_us"] for m in status], lw=0.8, label="QP")
        for m in rec.get("/adaptation", []):
            if m.get("loss_after") is not None:
                ax.axvline(m["t"], color="tab:green", lw=0.4, alpha=0.5)
        ax.legend(fontsize=7)
    ax.set_ylabel("time ($\\mu$s)")
    ax.set_xlabel("t (s)")
    fig.suptitle(f"{Path(path).name} (green lines: weight updates)")
    return fig


def paper_figures(results: Results, out_dir: str | os.PathLike[str], dpi: int = 130) -> list[Path]:
    """Writes every figure of a study as PNG files.

    Arguments:
        results: ``run_paper``'s result.
        out_dir: The directory (created if missing).
        dpi: Resolution. Default 130.

    Returns:
        The files written.

    Raises:
        KeyError: If ``results`` lacks an experiment.
        OSError: If a file cannot be written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = [
        ("vanderpol.png", vanderpol(results["vanderpol"])),
        ("cartpole.png", cartpole(results["cartpole"])),
        ("quadrotor_stabilization_error.png", quadrotor_errors(results["quadrotor_stabilization"])),
        ("quadrotor_tracking_error.png", quadrotor_errors(results["quadrotor_tracking"])),
        ("quadrotor_tracking_xz.png", tracking(results["quadrotor_tracking"])),
    ]
    written = []
    for name, fig in figures:
        path = out / name
        fig.savefig(path, dpi=dpi)
        written.append(path)
    return written
