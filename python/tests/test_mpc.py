"""MPC bindings: the OCP, prepare/feedback/step/solve, references, trajectories, reports,
fallback on QP failure, user constraints, models given as Python callables, bad input."""

import numpy as np
import pytest

import metampc

X0 = np.array([0.5, 0.0, 0.15, 0.0])


def cartpole_solver(**kwargs):
    return metampc.RtiSolver(metampc.Ocp.paper_cartpole(), metampc.Dynamics.cartpole(), **kwargs)


def test_paper_problems():
    cart, quad = metampc.Ocp.paper_cartpole(), metampc.Ocp.paper_quadrotor()
    assert (cart.state_dim, cart.input_dim, cart.horizon, cart.dt) == (4, 1, 20, 0.05)
    np.testing.assert_array_equal(np.diag(cart.state_weight), [5.0, 0.1, 5.0, 0.1])
    np.testing.assert_array_equal(cart.input_lower, [-10.0])
    assert (quad.state_dim, quad.input_dim) == (6, 2)
    np.testing.assert_allclose(quad.input_upper, [0.29668, 0.29668])


def test_ocp_validation():
    with pytest.raises(metampc.ConfigurationError, match="positive semidefinite"):
        metampc.Ocp(2, 1, np.array([[1.0, 2.0], [2.0, 1.0]]), [1.0])
    with pytest.raises(metampc.ConfigurationError, match="horizon"):
        metampc.Ocp(2, 1, [1.0, 1.0], [1.0], horizon=0)
    with pytest.raises(metampc.BadInputError, match=r"state_weight: expected shape \(2,\), got \(3,\)"):
        metampc.Ocp(2, 1, [1.0, 1.0, 1.0], [1.0])
    full = metampc.Ocp(2, 1, np.diag([1.0, 2.0]), [0.5], horizon=5, dt=0.1, input_lower=[-1.0], input_upper=[1.0])
    np.testing.assert_array_equal(full.state_weight, np.diag([1.0, 2.0]))
    np.testing.assert_array_equal(full.terminal_weight, np.diag([1.0, 2.0]))


def test_solve_converges_to_a_dynamically_feasible_plan():
    solver = cartpole_solver()
    solver.initialize(X0, np.zeros(1))
    report = solver.solve(X0)
    assert report.status == metampc.SqpStatus.CONVERGED, report
    assert report.step_norm < 1e-9
    xs, us = solver.predicted_states, solver.predicted_inputs
    assert xs.shape == (21, 4) and us.shape == (20, 1)
    np.testing.assert_allclose(xs[0], X0, atol=1e-12)
    model = metampc.Dynamics.cartpole()
    for k in range(20):
        np.testing.assert_allclose(model.rk4_step(xs[k], us[k], 0.05)[0], xs[k + 1], atol=1e-8)
    assert np.all(us >= -10.0 - 1e-9) and np.all(us <= 10.0 + 1e-9)


def test_iterated_rti_reaches_the_converged_solution():
    converged = cartpole_solver()
    converged.initialize(X0, np.zeros(1))
    converged.solve(X0)
    settings = metampc.RtiSettings(warm_start=metampc.WarmStart.KEEP, qp=metampc.QpSettings(tolerance=1e-10))
    rti = cartpole_solver(settings=settings)
    rti.initialize(X0, np.zeros(1))
    for _ in range(30):
        rti.step(X0)
    np.testing.assert_allclose(rti.predicted_inputs, converged.predicted_inputs, atol=1e-6)


def test_prepare_feedback_equals_step_and_writes_into_out():
    a, b = cartpole_solver(), cartpole_solver()
    for s in (a, b):
        s.initialize(X0, np.zeros(1))
    out = np.zeros(1)
    x = X0.copy()
    plant = metampc.Plant.analytic_cartpole()
    plant.reset(x)
    for _ in range(250):
        a.prepare()
        u_a = a.feedback(x, out=out)
        assert u_a is out
        u_b = b.step(x)
        np.testing.assert_array_equal(u_a, u_b)
        report = a.last_report
        assert report.status == metampc.SolverStatus.SOLVED and report.failure is None and report.solved
        assert report.qp_iterations > 0 and report.timings.total_us > 0
        plant.step(u_a)
        x = plant.state
    assert np.linalg.norm(x) < 0.05  # stabilized within 5 s with the exact model


def test_tracking_reference_along_the_horizon():
    solver = metampc.RtiSolver(metampc.Ocp.paper_quadrotor(), metampc.Dynamics.quadrotor())
    refs = np.stack([metampc.circle_reference(0.05 * k) for k in range(21)])
    hover = np.full(2, 0.5 * 0.027 * 9.81)
    solver.set_reference(refs, hover)
    np.testing.assert_array_equal(solver.state_reference, refs)
    np.testing.assert_array_equal(solver.input_reference, np.tile(hover, (20, 1)))
    solver.set_reference(np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))
    assert np.all(solver.state_reference[:, 2] == 1.0)
    with pytest.raises(metampc.BadInputError, match=r"expected shape \(6,\) or \(21, 6\), got \(20, 6\)"):
        solver.set_reference(refs[:20])


def test_infeasible_qp_falls_back_with_a_status():
    ocp = metampc.Ocp(
        4, 1, [5.0, 0.1, 5.0, 0.1], [0.1], horizon=20, dt=0.05, input_lower=[-10.0], input_upper=[10.0],
        state_lower=[-0.1, -1.0, -1.0, -1.0], state_upper=[0.1, 1.0, 1.0, 1.0],
    )
    solver = metampc.RtiSolver(ocp, metampc.Dynamics.cartpole())
    far = np.array([2.0, 3.0, 0.1, 0.0])
    solver.initialize(far, np.zeros(1))
    u = solver.step(far)
    report = solver.last_report
    assert report.status == metampc.SolverStatus.FALLBACK
    assert report.failure in (metampc.QpFailure.PRIMAL_INFEASIBLE, metampc.QpFailure.NUMERICAL, metampc.QpFailure.MAX_ITERATIONS)
    assert np.all(np.isfinite(u)) and -10.0 <= u[0] <= 10.0


def test_soft_state_box_keeps_the_qp_feasible():
    ocp = metampc.Ocp(
        4, 1, [5.0, 0.1, 5.0, 0.1], [0.1], input_lower=[-10.0], input_upper=[10.0],
        soft_state_lower=[-0.1, -np.inf, -np.inf, -np.inf], soft_state_upper=[0.1, np.inf, np.inf, np.inf],
    )
    solver = metampc.RtiSolver(ocp, metampc.Dynamics.cartpole())
    far = np.array([2.0, 0.0, 0.1, 0.0])
    solver.initialize(far, np.zeros(1))
    solver.step(far)
    assert solver.last_report.solved
    assert solver.slacks.shape == (20, 1) and solver.slacks.max() > 0.0


def test_user_constraint_is_respected():
    def force_below_one(x, u):
        return np.array([u[0] - 1.0]), np.zeros((1, 4)), np.array([[1.0]])

    solver = cartpole_solver(constraint=force_below_one, constraint_dim=1)
    x = np.array([-1.0, 0.0, 0.0, 0.0])
    solver.initialize(x, np.zeros(1))
    report = solver.solve(x)
    assert report.status == metampc.SqpStatus.CONVERGED
    assert solver.predicted_inputs.max() <= 1.0 + 1e-7
    free = cartpole_solver()
    free.initialize(x, np.zeros(1))
    free.solve(x)
    assert free.predicted_inputs.max() > 1.5
    with pytest.raises(metampc.ConfigurationError):
        cartpole_solver(constraint=force_below_one)


def test_python_callable_model_runs_inside_the_solver():
    builtin = metampc.Dynamics.cartpole()

    def f(x, u):
        return builtin(x, u)

    def jac(x, u):
        _, a, b = builtin.jacobians(x, u)
        return a, b

    callable_solver = metampc.RtiSolver(metampc.Ocp.paper_cartpole(), metampc.Dynamics.from_callable(f, 4, 1, jacobian=jac, velocity_rows=[1, 3]))
    reference = cartpole_solver()
    for s in (callable_solver, reference):
        s.initialize(X0, np.zeros(1))
    for _ in range(5):
        np.testing.assert_allclose(callable_solver.step(X0), reference.step(X0), rtol=1e-12, atol=1e-12)


def test_residual_solver_swaps_weights():
    mlp = metampc.Mlp([5, 32, 2], seed=1)
    model = metampc.ResidualDynamics(metampc.Dynamics.cartpole_nominal(), mlp)
    solver = metampc.RtiSolver(metampc.Ocp.paper_cartpole(), model)
    assert solver.has_residual and solver.qp_form == metampc.QpForm.RICCATI
    solver.initialize(X0, np.zeros(1))
    u_with = solver.step(X0).copy()
    solver.set_weights(np.zeros(mlp.num_params))
    nominal = metampc.RtiSolver(metampc.Ocp.paper_cartpole(), metampc.Dynamics.cartpole_nominal())
    solver.initialize(X0, np.zeros(1))
    nominal.initialize(X0, np.zeros(1))
    u_nominal = nominal.step(X0)
    # Same QP data; Clarabel keeps the equilibration of its first problem across updates, so the
    # solutions agree to the QP tolerance rather than bitwise.
    np.testing.assert_allclose(solver.step(X0), u_nominal, rtol=1e-5)
    assert abs(u_with[0] - u_nominal[0]) > 1e-6  # the random residual changed the plan
    with pytest.raises(metampc.ConfigurationError):
        nominal.set_weights(np.zeros(3))


def test_settings_and_bad_input():
    with pytest.raises(metampc.ConfigurationError, match="tolerance"):
        metampc.QpSettings(tolerance=-1.0)
    s = metampc.RtiSettings(qp_form=metampc.QpForm.SPARSE)
    assert cartpole_solver(settings=s).qp_form == metampc.QpForm.SPARSE
    # The structured path takes boxes only; the paper's problems have nothing else.
    assert cartpole_solver().qp_form == metampc.QpForm.RICCATI
    s = metampc.RtiSettings(qp_form=metampc.QpForm.RICCATI)
    assert cartpole_solver(settings=s).qp_form == metampc.QpForm.RICCATI
    assert not metampc.RtiSettings().qp.clarabel.equilibrate
    assert metampc.QpSettings.accurate().clarabel.iterative_refinement
    # Unset settings are the Rust defaults, nested as in Rust.
    d = metampc.RtiSettings()
    assert d.qp.tolerance == metampc.QpSettings.real_time().tolerance == metampc.QpSettings().tolerance
    assert d.offline_qp.tolerance == metampc.QpSettings.accurate().tolerance
    assert d.warm_start == metampc.WarmStart.SHIFT and d.qp_form == metampc.QpForm.AUTO
    equilibrated = metampc.ClarabelSettings(equilibrate=True)
    with pytest.raises(metampc.ConfigurationError, match="equilibrate"):
        metampc.RtiSettings(qp=metampc.QpSettings(clarabel=equilibrated), offline_qp=metampc.QpSettings.accurate())
    # Solved tightly, the scaled and the unscaled QP give the same step.
    scaled = cartpole_solver(settings=metampc.RtiSettings(qp=metampc.QpSettings(tolerance=1e-10, clarabel=equilibrated)))
    plain = cartpole_solver(settings=metampc.RtiSettings(qp=metampc.QpSettings(tolerance=1e-10)))
    np.testing.assert_allclose(scaled.step(X0), plain.step(X0), rtol=0, atol=1e-8)
    assert scaled.last_report.solved and plain.last_report.solved
    solver = cartpole_solver()
    with pytest.raises(metampc.BadInputError, match="not finite|non-finite"):
        solver.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(metampc.BadInputError, match=r"x0: expected shape \(4,\), got \(2,\)"):
        solver.step(np.zeros(2))
    with pytest.raises(metampc.BadInputError, match=r"out: expected shape \(1,\)"):
        solver.step(X0, out=np.zeros(3))
    with pytest.raises(metampc.BadInputError, match="dynamics"):
        metampc.RtiSolver(metampc.Ocp.paper_cartpole(), "not a model")
    with pytest.raises(metampc.ConfigurationError, match=r"\(n, m\)"):
        metampc.RtiSolver(metampc.Ocp.paper_cartpole(), metampc.Dynamics.quadrotor())


def test_a_step_budget_stops_the_step_and_says_so():
    # A budget that fits changes nothing.
    free, budgeted = cartpole_solver(), cartpole_solver(settings=metampc.RtiSettings(step_budget=10.0))
    np.testing.assert_array_equal(free.step(X0), budgeted.step(X0))
    assert not budgeted.last_report.out_of_budget and metampc.RtiSettings(step_budget=10.0).step_budget == 10.0
    # A nanosecond: the step returns the held plan's input, with the reason and the flag.
    starved = cartpole_solver(settings=metampc.RtiSettings(step_budget=1e-9))
    u = starved.step(X0)
    report = starved.last_report
    assert report.status == metampc.SolverStatus.FALLBACK and report.failure == metampc.QpFailure.MAX_TIME
    assert report.out_of_budget and not report.solved and np.all(np.isfinite(u))
    assert "step_budget=inf" in repr(metampc.RtiSettings())
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(metampc.ConfigurationError, match="step_budget"):
            metampc.RtiSettings(step_budget=bad)
    # The experiments take it in their "mpc" settings, and refuse a bad one.
    config = metampc.paper_config()["cartpole"]
    assert config["mpc"]["step_budget"] is None  # none: JSON has no infinity
    limited = metampc.run_cartpole(metampc.Mlp([5, 8, 2], seed=0),
                                   {"trials": 1, "duration": 0.2, "mpc": {"step_budget": 1e-9}})
    assert limited["config"]["mpc"]["step_budget"] == 1e-9
    with pytest.raises(metampc.ConfigurationError, match="step_budget"):
        metampc.run_cartpole(metampc.Mlp([5, 8, 2], seed=0), {"trials": 1, "mpc": {"step_budget": -1.0}})
