"""Side-by-side: the paper's quadrotor MPC with the [8, 64, 64, 64, 3] residual network, solved
in one process by

  (a) CasADi: a Gauss-Newton real-time iteration (one QP per control step, CasADi's bundled
      qpOASES by default), the way the authors' acados + L4CasADi pipeline works;
  (b) CasADi + IPOPT solving the NLP to convergence at every step (warm-started);
  (c) metampc's RTI solver (Rust; its default QP path, the Riccati interior point for these boxes),

in the same closed loop (the rapier quadrotor, stabilization at [0, 0, 1, 0, 0, 0]) from the
same initial states. Prints the median control-step time of each, its ratio to metampc, and the
final position error. The network is a fresh seeded initialization (or ``--weights FILE``, a
safetensors file such as a cached meta-learned init); all three solvers use the same weights,
checked to give the same dynamics to 1e-12.

    python python/benches/compare_casadi.py [--trials 2] [--duration 3] [--qp qpoases] [--no-jit]

The network enters CasADi as MX matrix products (what L4CasADi generates for an MLP), so
CasADi differentiates it symbolically; the RTI's QP data (stage sensitivities by one Jacobian
function mapped over the horizon, as acados does) are JIT-compiled to C by default. metampc
uses its batched input Jacobians.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

import metampc

SIZES = [8, 64, 64, 64, 3]
X_REF = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


@dataclass
class Run:
    """Step times (s) and final position errors of one solver over the trials."""

    name: str
    step_times: list[float] = field(default_factory=list)
    final_errors: list[float] = field(default_factory=list)
    qp_failures: int = 0
    linearization_times: list[float] = field(default_factory=list)


def casadi_dynamics(mlp: metampc.Mlp, nominal: metampc.Dynamics) -> ca.Function:
    """``f(x, u) = nominal(x, u) + [0, r1, 0, r2, 0, r3]`` with ``r = mlp([x; u])`` as CasADi MX."""
    x, u = ca.MX.sym("x", 6), ca.MX.sym("u", 2)
    # The nominal quadrotor of docs/protocol.md (systems), parameters read off metampc's model.
    _, _, dfdu = nominal.jacobians(np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), np.zeros(2))
    inv_mass, arm_over_inertia = dfdu[3, 0], dfdu[5, 1]
    gravity = -nominal(np.zeros(6), np.zeros(2))[3]
    thrust = u[0] + u[1]
    f_nominal = ca.vertcat(
        x[1],
        ca.sin(x[4]) * thrust * inv_mass,
        x[3],
        ca.cos(x[4]) * thrust * inv_mass - gravity,
        x[5],
        (u[1] - u[0]) * arm_over_inertia,
    )
    state = mlp.state_dict()
    h = ca.vertcat(x, u)
    layers = len(SIZES) - 1
    for i in range(layers):
        w, b = ca.DM(state[f"{2 * i}.weight"]), ca.DM(state[f"{2 * i}.bias"])
        h = ca.mtimes(w, h) + b
        if i + 1 < layers:
            h = ca.fmax(h, 0.0)
    residual = ca.vertcat(0.0, h[0], 0.0, h[1], 0.0, h[2])
    return ca.Function("f", [x, u], [f_nominal + residual])


def rk4(f: ca.Function, dt: float) -> ca.Function:
    x, u = ca.MX.sym("x", 6), ca.MX.sym("u", 2)
    k1 = f(x, u)
    k2 = f(x + dt / 2 * k1, u)
    k3 = f(x + dt / 2 * k2, u)
    k4 = f(x + dt * k3, u)
    return ca.Function("F", [x, u], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


class Problem:
    """The multiple-shooting NLP: w = [x_0, u_0, ..., x_{N-1}, u_{N-1}, x_N]."""

    def __init__(self, ocp: metampc.Ocp, f: ca.Function, u_ref: np.ndarray) -> None:
        self.n, self.m, self.horizon = ocp.state_dim, ocp.input_dim, ocp.horizon
        n, m, horizon = self.n, self.m, self.horizon
        step = rk4(f, ocp.dt)
        q, r, qn = (ca.DM(a) for a in (ocp.state_weight, ocp.input_weight, ocp.terminal_weight))
        w = ca.MX.sym("w", horizon * (n + m) + n)
        x0 = ca.MX.sym("x0", n)
        xs = [w[k * (n + m) : k * (n + m) + n] for k in range(horizon + 1)]
        us = [w[k * (n + m) + n : (k + 1) * (n + m)] for k in range(horizon)]
        xr, ur = ca.DM(X_REF), ca.DM(u_ref)
        cost = ca.MX(0)
        for k in range(horizon):
            ex, eu = xs[k] - xr, us[k] - ur
            cost += ca.bilin(q, ex, ex) + ca.bilin(r, eu, eu)
        cost += ca.bilin(qn, xs[horizon] - xr, xs[horizon] - xr)
        mapped = step.map(horizon)
        x_next = mapped(ca.horzcat(*xs[:horizon]), ca.horzcat(*us))
        defects = ca.vertcat(xs[0] - x0, ca.reshape(x_next - ca.horzcat(*xs[1:]), -1, 1))
        lower, upper = np.full(w.shape[0], -np.inf), np.full(w.shape[0], np.inf)
        for k in range(horizon):
            lower[k * (n + m) + n : (k + 1) * (n + m)] = ocp.input_lower
            upper[k * (n + m) + n : (k + 1) * (n + m)] = ocp.input_upper
        self.lower, self.upper = lower, upper
        self.size = w.shape[0]
        # Gauss-Newton: the cost is quadratic, so its Hessian is the exact cost Hessian and the
        # constraint curvature is dropped. The stage sensitivities come from one small Jacobian
        # function mapped over the horizon (as acados does), and the constraint Jacobian is
        # assembled from them block by block.
        hessian, gradient = ca.hessian(cost, w)
        xk, uk = ca.MX.sym("xk", n), ca.MX.sym("uk", m)
        fk = step(xk, uk)
        stage = ca.Function("stage", [xk, uk], [fk, ca.jacobian(fk, xk), ca.jacobian(fk, uk)]).map(horizon)
        phi, a_blocks, b_blocks = stage(ca.horzcat(*xs[:horizon]), ca.horzcat(*us))
        eye, zeros = ca.MX.eye(n), (lambda r, c: ca.MX(r, c))
        rows = [ca.horzcat(eye, ca.MX(n, w.shape[0] - n))]
        for k in range(horizon):
            a_k, b_k = a_blocks[:, k * n : (k + 1) * n], b_blocks[:, k * m : (k + 1) * m]
            left, right = k * (n + m), w.shape[0] - (k + 1) * (n + m) - n
            rows.append(ca.horzcat(zeros(n, left), a_k, b_k, -eye, zeros(n, right)))
        jacobian = ca.vertcat(*rows)
        stage_defects = ca.vertcat(xs[0] - x0, ca.reshape(phi - ca.horzcat(*xs[1:]), -1, 1))
        self.qp_data = ca.Function("qp_data", [w, x0], [hessian, gradient, jacobian, stage_defects])
        self.hessian_sparsity = hessian.sparsity()
        self.jacobian_sparsity = jacobian.sparsity()
        self.nlp: dict[str, Any] = {"x": w, "p": x0, "f": cost, "g": defects}

    def guess(self, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """States held at x0, inputs at u."""
        return np.concatenate([np.concatenate([x0, u])] * self.horizon + [x0])

    def shift(self, w: np.ndarray) -> np.ndarray:
        block = self.n + self.m
        return np.concatenate([w[block:-self.n], w[-block - self.n : -self.n], w[-self.n :]])

    def first_input(self, w: np.ndarray) -> np.ndarray:
        return w[self.n : self.n + self.m]


@contextlib.contextmanager
def quiet_stdout():
    """Silences C-level stdout (qpOASES prints its licence banner when a solver is made)."""
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


class CasadiRti:
    """One Gauss-Newton QP per control step, CasADi's conic interface."""

    def __init__(self, problem: Problem, qp: str, jit: bool) -> None:
        self.p = problem
        self.qp_data = problem.qp_data
        if jit:
            w, x0 = ca.MX.sym("w", problem.size), ca.MX.sym("x0", problem.n)
            jit_options: dict[str, Any] = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"], "verbose": False}}
            self.qp_data = ca.Function("qp_data_jit", [w, x0], list(problem.qp_data(w, x0)), jit_options)
        options: dict[str, Any] = {"error_on_fail": False}
        if qp == "qpoases":
            options.update({"printLevel": "none"})
        elif qp in ("osqp",):
            options.update({"osqp": {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6}})
        elif qp in ("qrqp", "hpipm"):
            options.update({"print_iter": False} if qp == "qrqp" else {})
        with quiet_stdout():
            self.solver = ca.conic("qp", qp, {"h": problem.hessian_sparsity, "a": problem.jacobian_sparsity}, options)
        self.first_solve = True
        self.w = np.zeros(problem.size)

    def start(self, x0: np.ndarray, u: np.ndarray) -> None:
        self.w = self.p.guess(x0, u)

    def step(self, x: np.ndarray) -> tuple[np.ndarray, bool]:
        self.w = self.p.shift(self.w)
        t0 = time.perf_counter()
        h, g, a, c = self.qp_data(self.w, x)
        self.linearization_time = time.perf_counter() - t0
        with quiet_stdout() if self.first_solve else contextlib.nullcontext():
            sol = self.solver(h=h, g=g, a=a, lba=-c, uba=-c, lbx=self.p.lower - self.w, ubx=self.p.upper - self.w)
        self.first_solve = False
        ok = self.solver.stats()["success"]
        if ok:
            self.w = self.w + np.asarray(sol["x"]).ravel()
        u = np.clip(self.p.first_input(self.w), self.p.lower[6:8], self.p.upper[6:8])
        return u, ok


class CasadiIpopt:
    """The NLP to convergence at every step, warm-started from the shifted last solution.

    The network's ReLU kinks leave IPOPT's dual infeasibility near 1e-2 once the objective has
    converged (it then cycles to its iteration limit), so it stops on its acceptable-level test:
    objective change below 1e-9 for 5 iterations with the constraints met to 1e-6."""

    def __init__(self, problem: Problem) -> None:
        self.p = problem
        options: dict[str, Any] = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-8,
            "ipopt.acceptable_tol": 1e-1,
            "ipopt.acceptable_iter": 5,
            "ipopt.acceptable_obj_change_tol": 1e-9,
            "ipopt.acceptable_constr_viol_tol": 1e-6,
            "ipopt.max_iter": 200,
        }
        self.solver = ca.nlpsol("ipopt", "ipopt", problem.nlp, options)
        self.w = np.zeros(problem.size)

    def start(self, x0: np.ndarray, u: np.ndarray) -> None:
        self.w = self.p.guess(x0, u)

    def step(self, x: np.ndarray) -> tuple[np.ndarray, bool]:
        sol = self.solver(x0=self.p.shift(self.w), p=x, lbx=self.p.lower, ubx=self.p.upper, lbg=0.0, ubg=0.0)
        ok = self.solver.stats()["success"]
        self.w = np.asarray(sol["x"]).ravel()
        return np.clip(self.p.first_input(self.w), self.p.lower[6:8], self.p.upper[6:8]), ok


class Metampc:
    """metampc's RTI through its Python bindings (the timing includes the binding overhead)."""

    def __init__(self, ocp: metampc.Ocp, model: metampc.ResidualDynamics, u_ref: np.ndarray) -> None:
        self.solver = metampc.RtiSolver(ocp, model)
        self.solver.set_reference(X_REF, u_ref)
        self.u = np.zeros(2)

    def start(self, x0: np.ndarray, u: np.ndarray) -> None:
        self.solver.initialize(x0, u)

    def step(self, x: np.ndarray) -> tuple[np.ndarray, bool]:
        self.solver.step(x, out=self.u)
        report = self.solver.last_report
        return self.u.copy(), bool(report is not None and report.solved)


def closed_loop(name: str, controller, initial_states: list[np.ndarray], steps: int, u_hover: np.ndarray) -> Run:
    run = Run(name)
    for x0 in initial_states:
        plant = metampc.Plant.rapier_quadrotor()
        plant.reset(x0)
        controller.start(x0, u_hover)
        x = plant.measure()
        for _ in range(steps):
            t0 = time.perf_counter()
            u, ok = controller.step(x)
            run.step_times.append(time.perf_counter() - t0)
            if hasattr(controller, "linearization_time"):
                run.linearization_times.append(controller.linearization_time)
            run.qp_failures += int(not ok)
            if not plant.step(u).running:
                break
            x = plant.measure()
        s = plant.state
        run.final_errors.append(float(np.hypot(s[0] - X_REF[0], s[2] - X_REF[2])))
    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=2, help="initial states (trial seeds 1..)")
    parser.add_argument("--duration", type=float, default=3.0, help="seconds of closed loop per trial")
    parser.add_argument("--qp", default="qpoases", help="CasADi conic plugin of the RTI (qpoases, osqp, hpipm, qrqp)")
    parser.add_argument("--no-jit", action="store_true", help="evaluate CasADi's linearization in its VM, not JIT-compiled C")
    parser.add_argument("--weights", type=Path, help="safetensors weights of the residual network")
    parser.add_argument("--skip-ipopt", action="store_true", help="leave out the (slow) IPOPT loop")
    args = parser.parse_args()

    mlp = metampc.Mlp.load(args.weights) if args.weights else metampc.Mlp(SIZES, seed=0)
    nominal = metampc.Dynamics.quadrotor_nominal()
    model = metampc.ResidualDynamics(nominal, mlp)
    ocp = metampc.Ocp.paper_quadrotor()
    _, _, dfdu = nominal.jacobians(X_REF, np.zeros(2))
    gravity = -nominal(np.zeros(6), np.zeros(2))[3]
    u_hover = np.full(2, gravity / (2.0 * dfdu[3, 0]))

    f = casadi_dynamics(mlp, nominal)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(20):
        x, u = rng.normal(size=6), rng.uniform(0.06, 0.29, size=2)
        worst = max(worst, float(np.max(np.abs(np.asarray(f(x, u)).ravel() - model(x, u)))))
    assert worst < 1e-12, f"CasADi and metampc dynamics differ by {worst:.2e}"

    distribution = metampc.InitialStateDistribution.quadrotor_stabilization()
    initial_states = [distribution.sample(seed) for seed in range(1, args.trials + 1)]
    steps = int(round(args.duration * 50))
    problem = Problem(ocp, f, u_hover)

    ours = Metampc(ocp, model, u_hover)
    runs = [closed_loop(f"metampc RTI ({str(ours.solver.qp_form).split('.')[-1].lower()})", ours, initial_states, steps, u_hover)]
    runs.append(closed_loop(f"CasADi RTI ({args.qp})", CasadiRti(problem, args.qp, not args.no_jit), initial_states, steps, u_hover))
    if not args.skip_ipopt:
        runs.append(closed_loop("CasADi + IPOPT (converged)", CasadiIpopt(problem), initial_states, steps, u_hover))

    base = statistics.median(runs[0].step_times)
    print(f"quadrotor stabilization, network {SIZES}, {args.trials} trials x {args.duration} s at 50 Hz")
    print(f"dynamics agree to {worst:.1e}")
    print(f"{'solver':<28} {'median step (ms)':>17} {'ratio':>8} {'final error (m)':>16} {'failed steps':>13}")
    for r in runs:
        med = statistics.median(r.step_times)
        print(
            f"{r.name:<28} {1e3 * med:>17.3f} {med / base:>7.1f}x {np.mean(r.final_errors):>16.2e} {r.qp_failures:>13d}"
        )
        if r.linearization_times:
            print(f"{'':<4}of which linearization (QP data): {1e3 * statistics.median(r.linearization_times):.3f} ms")


if __name__ == "__main__":
    main()
