"""Per-seed comparison with the authors' result files (yu-mei/MetaResidual-MPC, MIT licence).

The authors' repository holds, for every cart-pole seed 1-100 and quadrotor seed 31-50, a CSV of
each controller's trial (row 0 the initial state, every row a state and the input applied
there) and, for the cart-pole, per-seed success files. Nothing of it is committed here: this
script takes the path of a local clone, extracts what it needs at run time (cached as JSON under
``results/``, which git ignores), and then

1. runs our presets (``--presets``, default ``default authors``) from the authors' exact initial
   states (``protocol.initial_states = {"states": [...]}``) and reports, per controller, how many
   of their successes we reproduce, the per-seed differences of the time to stabilize (median,
   max) and, for the quadrotor, of the mean x-z error;
2. replays the authors' recorded trials through our controllers (``metampc.replay_trials``: our
   MPC at their states, our adapter learning from their inputs) to see where the two
   implementations part: our plant one period after each recorded state under the recorded
   input (the plant models), our inputs at their states (the plan and the input), our model's
   acceleration against the recorded one (the prediction), and when our updates ran;
3. checks the hypothesis that their learned controllers ran the previous trial's weights
   before their first update: their inputs before it against ours at the same states, fresh and
   with the weights carried from the replay of their previous trial.

    .venv/bin/python python/benches/compare_authors.py --authors-repo /path/to/MetaResidual-MPC

Prints tables; ``--json PATH`` also writes every number.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import time
from typing import Any

import numpy as np

import metampc

CONTROLLERS = {"nominal": "nominal", "mlp": "lightmlp", "meta_mlp": "metamlp"}
SYSTEMS = {
    # experiment: (folder, seeds, state columns, input columns)
    "cartpole": ("Cartpole", range(1, 101), ["x", "x_dot", "theta", "theta_dot"], ["u"]),
    "quadrotor_stabilization": (
        "Quadrotor_2D_Stabilization",
        range(31, 51),
        ["x", "x_dot", "z", "z_dot", "theta", "theta_dot"],
        ["u1", "u2"],
    ),
    "quadrotor_tracking": (
        "Quadrotor_2D_Tracking",
        range(31, 51),
        ["x", "x_dot", "z", "z_dot", "theta", "theta_dot"],
        ["u1", "u2"],
    ),
}
DT = 0.02
SUCCESS_NORM = 0.05


def read_csv(path: pathlib.Path) -> dict[str, np.ndarray]:
    """The columns of one of their result CSVs."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: np.asarray(data[name], dtype=float) for name in data.dtype.names or ()}


def extract(repo: pathlib.Path) -> dict[str, Any]:
    """Everything used from their repository: per experiment, controller and seed the recorded
    states and inputs, the reference columns, and the cart-pole success files."""
    out: dict[str, Any] = {}
    for experiment, (folder, seeds, xcols, ucols) in SYSTEMS.items():
        per_controller: dict[str, Any] = {}
        for ours, theirs in CONTROLLERS.items():
            trials = []
            for seed in seeds:
                path = repo / folder / "results" / f"{theirs}_seed{seed}.csv"
                if not path.exists():
                    raise SystemExit(f"missing {path}: is --authors-repo a clone of yu-mei/MetaResidual-MPC?")
                cols = read_csv(path)
                states = np.stack([cols[c] for c in xcols], axis=1)
                inputs = np.stack([cols[c] for c in ucols], axis=1)
                ref = np.stack([cols.get("x_ref", np.zeros(len(states))), cols.get("z_ref", np.zeros(len(states)))], axis=1)
                trials.append({"seed": seed, "states": states.tolist(), "inputs": inputs.tolist(), "ref": ref.tolist()})
            per_controller[ours] = trials
        out[experiment] = per_controller
    success: dict[str, Any] = {}
    for ours, theirs in CONTROLLERS.items():
        path = repo / "Cartpole" / "results" / f"{theirs}_success_rate.csv"
        table = np.loadtxt(path, delimiter=",")
        success[ours] = {"seeds": table[0].astype(int).tolist(), "success": table[1].tolist(), "time": table[2].tolist()}
    out["cartpole_success_files"] = success
    return out


def load(repo: pathlib.Path, cache: pathlib.Path) -> dict[str, Any]:
    if cache.exists():
        data = json.loads(cache.read_text())
        if data.get("repo") == str(repo.resolve()):
            return data
    data = extract(repo)
    data["repo"] = str(repo.resolve())
    cache.parent.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps(data))
    return data


def initial_states(data: dict[str, Any], experiment: str) -> list[list[float]]:
    """Row 0 of their files, the same for the three controllers of a seed (checked)."""
    starts = [t["states"][0] for t in data[experiment]["mlp"]]
    for c in CONTROLLERS:
        other = [t["states"][0] for t in data[experiment][c]]
        if not np.allclose(other, starts, atol=1e-12):
            raise SystemExit(f"{experiment}: the {c} files start elsewhere than the MLP's")
    return starts


def authors_time(states: np.ndarray) -> float | None:
    """Their time to stabilize: the first i with |x_{i+1}| < 0.05, as i dt."""
    norms = np.linalg.norm(states, axis=1)
    below = np.nonzero(norms[1:] < SUCCESS_NORM)[0]
    return float(below[0] * DT) if below.size else None


def authors_error(trial: dict[str, Any]) -> float:
    """Their quadrotor metric: the mean x-z error over every recorded instant."""
    x = np.asarray(trial["states"])
    ref = np.asarray(trial["ref"])
    return float(np.mean(np.hypot(x[:, 0] - ref[:, 0], x[:, 2] - ref[:, 1])))


def check_success_files(data: dict[str, Any]) -> list[str]:
    """Their success files against their trajectories, read with their time definition."""
    lines = []
    for c in CONTROLLERS:
        files = data["cartpole_success_files"][c]
        mismatches, successes = 0, 0
        for seed, ok, t, trial in zip(files["seeds"], files["success"], files["time"], data["cartpole"][c]):
            mine = authors_time(np.asarray(trial["states"]))
            successes += int(ok)
            if (mine is not None) != bool(ok) or (ok and abs(mine - t) > 1e-9):
                mismatches += 1
        lines.append(f"   {c:<9} success file {successes}/100; trajectories read with their rule disagree in {mismatches} seeds")
    return lines


def stats(values: list[float]) -> str:
    if not values:
        return "-"
    v = np.asarray(values)
    return f"median {np.median(v):+.3f}, max |.| {np.max(np.abs(v)):.3f} (n = {len(v)})"


def run_preset(preset: str, data: dict[str, Any], experiments: list[str], carry: str | None) -> dict[str, Any]:
    """Our experiments of `preset` from the authors' initial states."""
    config = metampc.paper_config(preset)
    results: dict[str, Any] = {}
    inits: dict[str, Any] = {}
    for experiment in experiments:
        cfg = dict(config[experiment])
        cfg["protocol"] = dict(cfg["protocol"], initial_states={"states": initial_states(data, experiment)})
        cfg["trials"] = len(SYSTEMS[experiment][1])
        cfg["first_seed"] = SYSTEMS[experiment][1][0]
        cfg["keep_trajectories"] = experiment == "cartpole"
        if carry is not None:
            cfg["carry_weights"] = carry
        if experiment == "cartpole":
            init, _ = metampc.meta_init("cartpole", config)
            results[experiment] = metampc.run_cartpole(init, cfg)
        else:
            system = "quadrotor"
            if experiment == "quadrotor_tracking" and config["tracking_init"] == "own":
                system = "quadrotor_tracking"
            init, _ = metampc.meta_init(system, config)
            task = metampc.QuadrotorTask.STABILIZE if experiment == "quadrotor_stabilization" else metampc.QuadrotorTask.TRACK
            results[experiment] = metampc.run_quadrotor(task, init, cfg)
        inits[experiment] = init
    results["_inits"] = inits
    return results


def agreement(data: dict[str, Any], ours: dict[str, Any]) -> tuple[list[str], dict[str, Any]]:
    """Per controller: their successes we reproduce, per-seed time and error differences."""
    lines: list[str] = []
    numbers: dict[str, Any] = {}
    for experiment in [e for e in SYSTEMS if e in ours]:
        lines.append(f"  {experiment}")
        for c in ours[experiment]["controllers"]:
            name = c["controller"]
            if name not in CONTROLLERS:
                continue
            theirs = data[experiment][name]
            row: dict[str, Any] = {}
            if experiment == "cartpole":
                their_t = [authors_time(np.asarray(t["states"])) for t in theirs]
                our_t = [t["stabilized_at"] for t in c["trials"]]
                both = [(a, b) for a, b in zip(our_t, their_t) if a is not None and b is not None]
                reproduced = sum(1 for a, b in zip(our_t, their_t) if a is not None and b is not None)
                theirs_ok = sum(1 for b in their_t if b is not None)
                ours_ok = sum(1 for a in our_t if a is not None)
                diffs = [a - b for a, b in both]
                row = {"their_successes": theirs_ok, "our_successes": ours_ok, "reproduced": reproduced,
                       "time_differences": diffs}
                mean = lambda v: float(np.mean(v)) if v else math.nan  # noqa: E731
                lines.append(
                    f"   {name:<9} theirs {theirs_ok:>3}/100 in {mean([b for b in their_t if b is not None]):.2f} s, ours "
                    f"{ours_ok:>3}/100 in {mean([a for a in our_t if a is not None]):.2f} s; their successes reproduced "
                    f"{reproduced}/{theirs_ok}; ours - theirs per seed: {stats(diffs)} s"
                )
            else:
                their_e = [authors_error(t) for t in theirs]
                our_e = [t["mean_position_error"] for t in c["trials"]]
                diffs = [a - b for a, b in zip(our_e, their_e)]
                corr = float(np.corrcoef(our_e, their_e)[0, 1]) if len(our_e) > 2 else math.nan
                row = {"their_errors": their_e, "our_errors": our_e, "differences": diffs, "correlation": corr}
                lines.append(
                    f"   {name:<9} theirs {np.mean(their_e):.4f} m, ours {np.mean(our_e):.4f} m (crashes "
                    f"{c['crashes']}); ours - theirs per seed: {stats(diffs)} m; correlation {corr:+.2f}"
                )
            numbers[f"{experiment}/{name}"] = row
    return lines, numbers


def records(trials: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Their trials as replay records: K + 1 states and the K inputs between them."""
    return [{"states": t["states"], "inputs": t["inputs"][:-1]} for t in trials]


def replay(data: dict[str, Any], experiment: str, controller: str, preset: str, init: Any, carry: str) -> list[dict[str, Any]]:
    cfg = dict(metampc.paper_config(preset)[experiment])
    cfg["first_seed"] = SYSTEMS[experiment][1][0]
    cfg["carry_weights"] = carry
    cfg["trials"] = len(SYSTEMS[experiment][1])
    return metampc.replay_trials(experiment, init, records(data[experiment][controller]), config=cfg,
                                 controller=controller, preset=preset)


def input_gap(replayed: dict[str, Any], trial: dict[str, Any], window: range) -> float:
    ours = np.asarray(replayed["inputs"])
    theirs = np.asarray(trial["inputs"])
    steps = [k for k in window if k < len(ours)]
    return float(np.mean(np.abs(ours[steps] - theirs[steps]))) if steps else math.nan


def parting(data: dict[str, Any], ours: dict[str, Any], preset: str, init: Any, nominal_replay: list[dict[str, Any]]) -> tuple[list[str], Any]:
    """Where our MLP's cart-pole trajectory and theirs part, seed by seed, and what differs there."""
    mlp = next(c for c in ours["cartpole"]["controllers"] if c["controller"] == "mlp")
    theirs = data["cartpole"]["mlp"]
    replayed = replay(data, "cartpole", "mlp", preset, init, "off")
    nominal_gap = np.median([input_gap(r, t, range(0, 499)) for r, t in zip(nominal_replay, data["cartpole"]["nominal"])])
    rows = []
    counts: dict[str, int] = {}
    for trial, result, rep in zip(theirs, mlp["trials"], replayed):
        x_theirs = np.asarray(trial["states"])
        x_ours = np.asarray(result["trajectory"][0])[: len(x_theirs)]
        plant_next = np.asarray(rep["plant_next"])
        plant_err = np.linalg.norm(plant_next - x_theirs[1 : len(plant_next) + 1], axis=1)
        envelope = np.concatenate([[0.0], np.cumsum(plant_err)])[: len(x_ours)]
        gap = np.linalg.norm(x_ours - x_theirs[: len(x_ours)], axis=1)
        beyond = np.nonzero(gap > np.maximum(3.0 * envelope, 0.01))[0]
        if beyond.size == 0:
            rows.append({"seed": trial["seed"], "parts_at": None})
            counts["never"] = counts.get("never", 0) + 1
            continue
        k = int(beyond[0])
        window = range(max(0, k - 10), k)
        u_gap = input_gap(rep, trial, window)
        acc_err = float(np.mean(np.linalg.norm(np.asarray(rep["model_acceleration"])[list(window)]
                                               - np.asarray(rep["measured_acceleration"])[list(window)], axis=1))) if window else math.nan
        first_update = min((s for s, outcome in rep["updates"] if outcome == "accepted"), default=None)
        if u_gap <= 3.0 * nominal_gap:
            what = "plant"
        elif first_update is None or k <= first_update + 1:
            what = "prediction (before the first update)"
        else:
            what = "update"
        counts[what] = counts.get(what, 0) + 1
        rows.append({"seed": trial["seed"], "parts_at": k * DT, "state_gap": float(gap[k]), "plant_envelope": float(envelope[k]),
                     "input_gap_before": u_gap, "model_acceleration_error": acc_err,
                     "first_update_at": None if first_update is None else first_update * DT, "what": what})
    lines = [f"   nominal MPCs at the same recorded states: median |du| {nominal_gap:.3f} N (the agreement of the two MPCs)"]
    parted = [r for r in rows if r["parts_at"] is not None]
    if parted:
        lines.append(f"   runs part (state gap > 3 x accumulated one-step plant mismatch, and > 0.01) in {len(parted)}/100 seeds, "
                     f"median at {np.median([r['parts_at'] for r in parted]):.2f} s")
    lines.append("   what differs in the 10 steps before: " + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())))
    for r in parted[:10]:
        lines.append(f"     seed {r['seed']:>3}: at {r['parts_at']:.2f} s (gap {r['state_gap']:.3f}, envelope {r['plant_envelope']:.3f}); "
                     f"|du| at their states {r['input_gap_before']:.3f} N; |a_model - a_rec| {r['model_acceleration_error']:.3f}; "
                     f"first update {r['first_update_at']} s -> {r['what']}")
    return lines, rows


def carry_check(data: dict[str, Any], experiment: str, preset: str, init: Any, window: range, unit: float) -> tuple[list[str], Any]:
    """Their inputs before the first update against ours at their states: nominal, fresh, carried."""
    lines = []
    numbers: dict[str, Any] = {}
    for controller in ("mlp", "meta_mlp"):
        theirs = data[experiment][controller]
        gaps = {}
        gaps["nominal MPC"] = [input_gap(r, t, window) for r, t in zip(replay(data, experiment, "nominal", preset, init, "off"), theirs)]
        gaps["fresh"] = [input_gap(r, t, window) for r, t in zip(replay(data, experiment, controller, preset, init, "off"), theirs)]
        gaps["carried"] = [input_gap(r, t, window) for r, t in
                           zip(replay(data, experiment, controller, preset, init, "until_first_update"), theirs)]
        closer = sum(1 for f, c in zip(gaps["fresh"], gaps["carried"]) if c < f)
        seeds = [t["seed"] for t in theirs]
        lines.append(f"   {controller:<9} mean |u_ours - u_theirs| over steps {window.start}-{window.stop - 1} at their states "
                     f"(x {unit:g}): " + ", ".join(f"{k} {np.median(v) * unit:.2f} (median)" for k, v in gaps.items())
                     + f"; carried closer than fresh in {closer}/{len(theirs)} seeds")
        first = {k: v[0] * unit for k, v in gaps.items()}
        lines.append(f"             first seed ({seeds[0]}): " + ", ".join(f"{k} {v:.2f}" for k, v in first.items()))
        numbers[controller] = {"seeds": seeds, **gaps}
    return lines, numbers


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--authors-repo", type=pathlib.Path, required=True, help="a local clone of yu-mei/MetaResidual-MPC")
    parser.add_argument("--presets", nargs="+", default=["default", "authors"])
    parser.add_argument("--experiments", nargs="+", default=list(SYSTEMS), choices=list(SYSTEMS))
    parser.add_argument("--carry", nargs="*", default=["full", "until_first_update"],
                        help="carry_weights modes to run beside fresh trials (not for the default preset)")
    parser.add_argument("--extracted", type=pathlib.Path, default=pathlib.Path("results/authors_extracted.json"),
                        help="where the extracted files are cached (git-ignored)")
    parser.add_argument("--json", type=pathlib.Path, default=None)
    parser.add_argument("--no-replay", action="store_true", help="skip the replays (parts 2 and 3)")
    args = parser.parse_args()
    started = time.time()
    data = load(args.authors_repo, args.extracted)
    report: dict[str, Any] = {}
    print("Their success files against their trajectories (their time definition):")
    print("\n".join(check_success_files(data)))
    for preset in args.presets:
        for carry in ([None, *args.carry] if preset != "default" else [None]):
            label = preset if carry is None else f"{preset}, carry_weights = {carry}"
            print(f"\n== preset {label}: from the authors' initial states")
            ours = run_preset(preset, data, args.experiments, carry)
            lines, numbers = agreement(data, ours)
            print("\n".join(lines))
            report[label] = {"agreement": numbers}
            if carry is None and not args.no_replay and "cartpole" in ours:
                init = ours["_inits"]["cartpole"]
                nominal = replay(data, "cartpole", "nominal", preset, init, "off")
                print("  cart-pole MLP, step by step from the same start (replays at their states):")
                pl, rows = parting(data, ours, preset, init, nominal)
                print("\n".join(pl))
                report[label]["parting"] = rows
                print("  before the first update, their inputs against ours at their states (hypothesis: carried weights):")
                cl, cn = carry_check(data, "cartpole", preset, init, range(10, 20), 1.0)
                print("\n".join(cl) + "   [N]")
                report[label]["carry_check"] = {"cartpole": cn}
                if "quadrotor_stabilization" in ours:
                    ql, qn = carry_check(data, "quadrotor_stabilization", preset, ours["_inits"]["quadrotor_stabilization"],
                                         range(25, 50), 1000.0)
                    print("\n".join(ql) + "   [mN]")
                    report[label]["carry_check"]["quadrotor_stabilization"] = qn
    print(f"\nfinished in {time.time() - started:.0f} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
