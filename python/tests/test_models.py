"""Dynamics bindings: built-in models against their equations, Jacobians and RK4 sensitivities
against finite differences, Python-callable models, residual composition, bad input."""

import numpy as np
import pytest

import metampc

H = 1e-6


def central_jacobians(f, x, u):
    fx = np.stack([(f(x + H * e, u) - f(x - H * e, u)) / (2 * H) for e in np.eye(x.size)], axis=1)
    fu = np.stack([(f(x, u + H * e) - f(x, u - H * e)) / (2 * H) for e in np.eye(u.size)], axis=1)
    return fx, fu


MODELS = {
    "van_der_pol": (lambda: metampc.Dynamics.van_der_pol(mu=0.4, with_input=True), 2, 1),
    "cartpole": (metampc.Dynamics.cartpole, 4, 1),
    "cartpole_nominal": (metampc.Dynamics.cartpole_nominal, 4, 1),
    "quadrotor": (metampc.Dynamics.quadrotor, 6, 2),
    "quadrotor_nominal": (metampc.Dynamics.quadrotor_nominal, 6, 2),
}


@pytest.mark.parametrize("name", MODELS)
def test_jacobians_match_finite_differences(name, rng):
    make, n, m = MODELS[name]
    model = make()
    assert (model.state_dim, model.input_dim) == (n, m)
    for _ in range(5):
        x, u = rng.normal(size=n), rng.uniform(0.05, 0.3, size=m)
        f, fx, fu = model.jacobians(x, u)
        np.testing.assert_allclose(f, model(x, u), rtol=0, atol=0)
        fx_fd, fu_fd = central_jacobians(model, x, u)
        np.testing.assert_allclose(fx, fx_fd, atol=1e-6 * max(1.0, np.abs(fx).max()))
        np.testing.assert_allclose(fu, fu_fd, atol=1e-6 * max(1.0, np.abs(fu).max()))


def test_quadrotor_equations():
    q = metampc.Dynamics.quadrotor()
    x, u = np.array([0.1, 0.2, 1.0, -0.1, 0.3, 0.5]), np.array([0.1, 0.2])
    mass, inertia, lever = 0.027, 1.4e-5, 0.0397 / np.sqrt(2)
    expected = [x[1], np.sin(x[4]) * u.sum() / mass, x[3], np.cos(x[4]) * u.sum() / mass - 9.81, x[5], (u[1] - u[0]) * lever / inertia]
    np.testing.assert_allclose(q(x, u), expected, rtol=1e-14)


def test_van_der_pol_equations():
    v = metampc.Dynamics.van_der_pol(mu=0.3)
    x = np.array([0.7, -0.4])
    np.testing.assert_allclose(v(x), [x[1], 0.3 * (1 - x[0] ** 2) * x[1] - x[0]], rtol=1e-15)
    assert v.input_dim == 0


def test_rk4_sensitivities_match_finite_differences(rng):
    model = metampc.Dynamics.cartpole()
    x, u = rng.normal(size=4) * 0.3, np.array([1.5])
    nxt, a, b = model.rk4_step(x, u, 0.05, substeps=2)
    step = lambda xx, uu: model.rk4_step(xx, uu, 0.05, substeps=2)[0]  # noqa: E731
    a_fd, b_fd = central_jacobians(step, x, u)
    np.testing.assert_allclose(a, a_fd, atol=1e-7)
    np.testing.assert_allclose(b, b_fd, atol=1e-7)
    assert nxt.shape == (4,)


def test_callable_model_with_and_without_jacobian_matches_builtin(rng):
    builtin = metampc.Dynamics.van_der_pol(mu=0.4, with_input=True)

    def f(x, u):
        return np.array([x[1], 0.4 * (1 - x[0] ** 2) * x[1] - x[0] + u[0]])

    def jac(x, u):
        return (np.array([[0.0, 1.0], [-0.8 * x[0] * x[1] - 1.0, 0.4 * (1 - x[0] ** 2)]]), np.array([[0.0], [1.0]]))

    exact = metampc.Dynamics.from_callable(f, 2, 1, jacobian=jac)
    differenced = metampc.Dynamics.from_callable(f, 2, 1)
    assert exact.velocity_rows == [1]
    for _ in range(5):
        x, u = rng.normal(size=2), rng.normal(size=1)
        ref = builtin.jacobians(x, u)
        for got, want in zip(exact.jacobians(x, u), ref):
            np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14)
        for got, want in zip(differenced.jacobians(x, u), ref):
            np.testing.assert_allclose(got, want, atol=1e-7)


def test_callable_model_errors_are_reported():
    def broken(x, u):
        raise ZeroDivisionError("boom")

    model = metampc.Dynamics.from_callable(broken, 2, 1)
    with pytest.raises(metampc.SolverError, match="boom"):
        model(np.zeros(2), np.zeros(1))
    wrong = metampc.Dynamics.from_callable(lambda x, u: np.zeros(3), 2, 1)
    with pytest.raises(metampc.MetampcError, match=r"expected shape \(2,\), got \(3,\)"):
        wrong(np.zeros(2), np.zeros(1))
    with pytest.raises(metampc.ConfigurationError):
        metampc.Dynamics.from_callable(lambda x, u: x, 2, 1, velocity_rows=[5])


def test_residual_adds_the_network_on_velocity_rows(rng):
    nominal = metampc.Dynamics.quadrotor_nominal()
    mlp = metampc.Mlp([8, 16, 3], seed=4)
    model = metampc.ResidualDynamics(nominal, mlp)
    assert model.rows == [1, 3, 5]
    x, u = rng.normal(size=6), rng.uniform(0.06, 0.2, size=2)
    r = mlp(np.concatenate([x, u])[None, :])[0]
    expected = nominal(x, u)
    expected[[1, 3, 5]] += r
    np.testing.assert_allclose(model(x, u), expected, rtol=1e-14, atol=1e-14)
    f, fx, fu = model.jacobians(x, u)
    fx_fd, fu_fd = central_jacobians(model, x, u)
    np.testing.assert_allclose(fx, fx_fd, atol=1e-6)
    np.testing.assert_allclose(fu, fu_fd, atol=1e-5)
    model.residual_enabled = False
    np.testing.assert_allclose(model(x, u), nominal(x, u), rtol=0, atol=0)
    model.residual_enabled = True
    model.set_weights(np.zeros(mlp.num_params))
    np.testing.assert_allclose(model(x, u), nominal(x, u), rtol=0, atol=0)


def test_bad_input_names_shapes():
    model = metampc.Dynamics.cartpole()
    with pytest.raises(ValueError, match=r"x: expected shape \(4,\), got \(3,\)"):
        model(np.zeros(3), np.zeros(1))
    with pytest.raises(metampc.BadInputError, match="dtype"):
        model(np.zeros(4, dtype=np.float32), np.zeros(1))
    with pytest.raises(metampc.BadInputError, match=r"u: expected shape \(1,\)"):
        model(np.zeros(4))
    with pytest.raises(metampc.BadInputError, match="not finite"):
        model(np.array([0.0, np.nan, 0.0, 0.0]), np.zeros(1))
    with pytest.raises(metampc.ConfigurationError):
        metampc.CartPoleParams(cart_mass=-1.0)
    with pytest.raises(metampc.ConfigurationError):
        metampc.ResidualDynamics(model, metampc.Mlp([4, 8, 2]))
    residual = metampc.ResidualDynamics(model, metampc.Mlp([5, 8, 2]))
    with pytest.raises(metampc.BadInputError, match="params"):
        residual.set_weights(np.zeros(3))
