"""The closed loop on the users' simulators: nominal / MLP / MetaMLP on MuJoCo's
InvertedPendulum-v5 and on the paper's cart-pole and quadrotor in PyBullet.

    .venv/bin/python python/benches/plants.py [--cache-dir results/cache] [--json results/plants.json]
        [--only mujoco pybullet ablation] [--cartpole-trials 100] [--quadrotor-trials 20]

- MuJoCo: ``InvertedPendulum-v5`` at 50 Hz (one RK4 step of 0.02 s per control step), our
  cart-pole initial states with the cart within +-0.5 m, the paper's MPC for its 300 N motor
  (``metampc.plants.mujoco.paper_like_ocp``), two nominal guesses: the parameters read off the
  model (``nominal_guess``) and the same times 0.66 (the paper's nominal ratio). The MetaMLP
  starts from the cached cart-pole init of the paper pipeline (``metampc.meta_inits()``),
  meta-trained on our cart-pole task family only.
- PyBullet: the ablation rows ``default`` and ``plant: PyBullet`` (the same trials on rapier and
  on PyBullet, our 250 Hz and 9.81), then PyBullet at the authors' 50 Hz and g = 9.8.

Prints markdown tables (success / time to stabilize for the cart-poles, mean x-z error for the
quadrotor; mean, median, crashes) and writes every result to the JSON file.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import metampc
from metampc.plants import mujoco as mj


def _num(v, digits):
    return "-" if v is None else f"{v:.{digits}f}"


def cartpole_row(name, c):
    t = c["time_to_stabilize"]
    return (
        f"| {name} | {c['controller']} | {c['success_rate'] * 100:.0f} % | {_num(t['mean'], 2)} +- {_num(t['std'], 2)} s "
        f"| {c['mean_position_error']['mean']:.4f} | {c['median_position_error']:.4f} | {c['crashes']} "
        f"| {c['mean_step_us']:.0f} |"
    )


def quadrotor_row(name, c):
    e = c["mean_position_error"]
    return (
        f"| {name} | {c['controller']} | {e['mean']:.4f} +- {e['std']:.4f} | {c['median_position_error']:.4f} "
        f"| {c['crashes']} | {c['steady_z_error']['mean']:.4f} | {c['mean_step_us']:.0f} |"
    )


CART_HEAD = (
    "| plant | controller | success | time to stabilize | mean state-norm error | median | crashes | step (us) |\n"
    "|---|---|---|---|---|---|---|---|"
)
QUAD_HEAD = (
    "| plant | controller | mean x-z error (m) | median | crashes | steady z error | step (us) |\n"
    "|---|---|---|---|---|---|---|"
)


def mujoco(inits, trials, out):
    env = mj.make_env()
    guess, limit = mj.nominal_guess(env), mj.force_limit(env)
    env.close()
    ocp = mj.paper_like_ocp(limit)
    config = {"trials": trials, "protocol": {"initial_states": mj.INITIAL_STATES}}
    lines = [CART_HEAD]
    for label, nominal in [
        ("MuJoCo, nominal read off the model", guess),
        ("MuJoCo, nominal x 0.66", {k: 0.66 * v for k, v in guess.items()}),
    ]:
        started = time.perf_counter()
        r = metampc.run_cartpole(inits["cartpole"], config, plant=mj.inverted_pendulum, nominal=nominal, ocp=ocp)
        r["seconds"] = time.perf_counter() - started
        r["nominal"] = nominal
        out[label] = r
        lines += [cartpole_row(label, c) for c in r["controllers"]]
        print(f"{label}: {r['seconds']:.0f} s", flush=True)
        print("\n".join(lines), flush=True)
    return "\n".join(lines)


def pybullet_ablation(cache_dir, out):
    started = time.perf_counter()
    r = metampc.run_ablations(cache_dir=cache_dir, factors=["default", "plant: PyBullet"], progress=True)
    out["ablation"] = r
    print(f"ablation rows: {time.perf_counter() - started:.0f} s", flush=True)
    return r["table"]


def pybullet_authors(inits, cart_trials, quad_trials, out):
    authors = {"plant": "pybullet", "physics_substeps": 1, "gravity": 9.8}
    cart = metampc.run_cartpole(inits["cartpole"], {**authors, "trials": cart_trials})
    out["pybullet 50 Hz g 9.8 cartpole"] = cart
    lines = [CART_HEAD] + [cartpole_row("PyBullet 50 Hz, g 9.8", c) for c in cart["controllers"]]
    print("\n".join(lines), flush=True)
    text = "\n".join(lines) + "\n\n" + QUAD_HEAD
    for task, key in [(metampc.QuadrotorTask.STABILIZE, "stabilization"), (metampc.QuadrotorTask.TRACK, "tracking")]:
        r = metampc.run_quadrotor(task, inits["quadrotor"], {**authors, "trials": quad_trials})
        out[f"pybullet 50 Hz g 9.8 quadrotor {key}"] = r
        rows = "\n".join(quadrotor_row(f"PyBullet 50 Hz, g 9.8, {key}", c) for c in r["controllers"])
        print(rows, flush=True)
        text += "\n" + rows
    return text


class _Inits(dict):
    """The cached meta-inits of the paper pipeline, each trained (or loaded) when first used."""

    def __init__(self, cache_dir):
        super().__init__()
        self.cache_dir = cache_dir

    def __missing__(self, system):
        self[system] = metampc.meta_init(system, cache_dir=self.cache_dir, progress=True)[0]
        return self[system]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cache-dir", default="results/cache")
    p.add_argument("--json", default="results/plants.json")
    p.add_argument("--only", nargs="*", default=["mujoco", "pybullet", "ablation"])
    p.add_argument("--cartpole-trials", type=int, default=100)
    p.add_argument("--quadrotor-trials", type=int, default=20)
    args = p.parse_args()
    print(f"threads: {os.cpu_count()} cores", flush=True)
    inits = _Inits(args.cache_dir)
    out = {}
    tables = []
    if "mujoco" in args.only:
        tables.append(mujoco(inits, args.cartpole_trials, out))
    if "ablation" in args.only:
        tables.append(pybullet_ablation(args.cache_dir, out))
    if "pybullet" in args.only:
        tables.append(pybullet_authors(inits, args.cartpole_trials, args.quadrotor_trials, out))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out))
    print("\n\n".join(tables))


if __name__ == "__main__":
    main()
