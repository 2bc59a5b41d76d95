"""``Dynamics.from_casadi``: CasADi's cart-pole and quadrotor against the built-in models (values,
Jacobians, RTI steps), the compiled-library cache, refused functions and the fallback without
a C compiler."""

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

casadi = pytest.importorskip("casadi")

import metampc  # noqa: E402
from metampc.casadi import (  # noqa: E402
    CasadiFallbackWarning,
    CasadiFreeSymbolsError,
    CasadiShapeError,
    cartpole_function,
    quadrotor_function,
)

NOMINAL_CART = dict(cart_mass=1.0 * 0.66, pole_mass=0.1 * 0.66, half_length=0.5 * 0.66)
NOMINAL_QUAD = dict(mass=0.027 * 0.66, inertia=1.4e-5 * 0.8)


def assert_close(a, b, what):
    """Agreement to 1e-12 relative to the largest entry (the quadrotor's Jacobians reach 2.5e3)."""
    scale = max(1.0, float(np.abs(b).max()))
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale, err_msg=what)


def compare_models(compiled, builtin, n, m, rng, u_low, u_high):
    for _ in range(50):
        x, u = rng.uniform(-3, 3, size=n), rng.uniform(u_low, u_high, size=m)
        f, a, b = compiled.jacobians(x, u)
        fe, ae, be = builtin.jacobians(x, u)
        assert_close(f, fe, "f")
        assert_close(a, ae, "df/dx")
        assert_close(b, be, "df/du")
        assert_close(compiled(x, u), fe, "f via __call__")


def test_cartpole_and_quadrotor_match_the_built_in_models(tmp_path, rng):
    cart = metampc.Dynamics.from_casadi(cartpole_function(**NOMINAL_CART), cache_dir=tmp_path)
    assert "compiled" in repr(cart)
    assert cart.velocity_rows == [2, 3]  # the default: the second half of the state
    compare_models(cart, metampc.Dynamics.cartpole_nominal(), 4, 1, rng, -10, 10)
    quad = metampc.Dynamics.from_casadi(quadrotor_function(**NOMINAL_QUAD), cache_dir=tmp_path, velocity_rows=[1, 3, 5])
    assert quad.velocity_rows == [1, 3, 5]
    compare_models(quad, metampc.Dynamics.quadrotor_nominal(), 6, 2, rng, 0.05, 0.3)


def test_an_mx_function_and_row_vector_arguments_compile_too(tmp_path, rng):
    sx = cartpole_function()
    x, u = casadi.MX.sym("x", 1, 4), casadi.MX.sym("u", 1, 1)  # a row-vector state
    mx = casadi.Function("cartpole_mx", [x, u], [sx(x.T, u).T])
    assert mx.is_a("MXFunction")
    model = metampc.Dynamics.from_casadi(mx, cache_dir=tmp_path)
    compare_models(model, metampc.Dynamics.cartpole(), 4, 1, rng, -10, 10)


def test_central_differences_when_jacobians_are_not_generated(tmp_path, rng):
    model = metampc.Dynamics.from_casadi(cartpole_function(), jacobians=False, cache_dir=tmp_path)
    builtin = metampc.Dynamics.cartpole()
    x, u = rng.uniform(-1, 1, size=4), np.array([2.0])
    f, a, b = model.jacobians(x, u)
    fe, ae, be = builtin.jacobians(x, u)
    assert_close(f, fe, "f")
    np.testing.assert_allclose(a, ae, atol=1e-7)
    np.testing.assert_allclose(b, be, atol=1e-7)


def solver(ocp, model, x0, reference, u_ref):
    s = metampc.RtiSolver(ocp, model)
    s.set_reference(reference, u_ref)
    s.initialize(x0, u_ref)
    return s


def test_rti_steps_match_the_built_in_steps(tmp_path):
    cases = [
        (
            metampc.Ocp.paper_cartpole(),
            cartpole_function(**NOMINAL_CART),
            metampc.Dynamics.cartpole_nominal(),
            metampc.Dynamics.cartpole_nominal(),
            np.array([1.2, 0.05, 0.15, -0.05]),
            np.zeros(4),
            np.zeros(1),
        ),
        (
            metampc.Ocp.paper_quadrotor(),
            quadrotor_function(**NOMINAL_QUAD),
            metampc.Dynamics.quadrotor_nominal(),
            metampc.Dynamics.quadrotor(),
            np.array([0.8, 0.05, 0.6, -0.05, 0.15, 0.0]),
            np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
            np.full(2, 0.5 * 0.027 * 0.66 * 9.81),
        ),
    ]
    for ocp, f, builtin, plant, x0, reference, u_ref in cases:
        compiled = metampc.Dynamics.from_casadi(f, cache_dir=tmp_path)
        a, b = solver(ocp, builtin, x0, reference, u_ref), solver(ocp, compiled, x0, reference, u_ref)
        x = x0.copy()
        for _ in range(60):
            ua, ub = a.step(x), b.step(x)
            np.testing.assert_allclose(ub, ua, rtol=0, atol=1e-9)
            np.testing.assert_allclose(b.predicted_states, a.predicted_states, rtol=0, atol=1e-9)
            x = plant.rk4_step(x, ua, 0.02, 5)[0]


def library_files(cache: Path):
    libs = sorted(cache.glob("*.so"))
    assert len(libs) == 1, libs
    return libs[0], libs[0].with_name(libs[0].name + ".check")


def replace(path: Path, data: bytes):
    """Writes by rename, as a corruption that a loaded library survives."""
    tmp = path.with_name(path.name + ".replacement")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def test_a_corrupted_or_stale_cache_file_is_rebuilt(tmp_path, rng):
    f = cartpole_function()
    metampc.Dynamics.from_casadi(f, cache_dir=tmp_path)
    lib, check = library_files(tmp_path)
    good, record = lib.read_bytes(), check.read_text()
    # An intact library is reused, not rebuilt.
    stamp = lib.stat().st_mtime_ns
    metampc.Dynamics.from_casadi(f, cache_dir=tmp_path)
    assert lib.stat().st_mtime_ns == stamp
    # Truncated, then one flipped byte: both rebuilt to the same bytes, and the model works.
    corrupted = bytearray(good)
    corrupted[len(good) // 2] ^= 0x40
    for broken in (good[: len(good) // 3], bytes(corrupted)):
        replace(lib, broken)
        model = metampc.Dynamics.from_casadi(f, cache_dir=tmp_path)
        assert lib.read_bytes() == good
        compare_models(model, metampc.Dynamics.cartpole(), 4, 1, rng, -10, 10)
    # Stale: the record names another build.
    replace(check, record.replace("key=", "key=0").encode())
    metampc.Dynamics.from_casadi(f, cache_dir=tmp_path)
    assert check.read_text() == record
    # No record at all.
    check.unlink()
    metampc.Dynamics.from_casadi(f, cache_dir=tmp_path)
    assert check.read_text() == record
    assert not list(tmp_path.glob(".*tmp*"))


def test_wrong_functions_are_refused_with_what_is_wrong(tmp_path):
    x, u, p = casadi.SX.sym("x", 2), casadi.SX.sym("u", 1), casadi.SX.sym("p", 1)
    with pytest.raises(CasadiShapeError, match="expected 2 inputs"):
        metampc.Dynamics.from_casadi(casadi.Function("f", [x, u, p], [x]), cache_dir=tmp_path)
    with pytest.raises(CasadiShapeError, match="1 output"):
        metampc.Dynamics.from_casadi(casadi.Function("f", [x, u], [x, x]), cache_dir=tmp_path)
    X = casadi.SX.sym("X", 2, 2)
    with pytest.raises(CasadiShapeError, match="expected a vector, got shape 2 x 2"):
        metampc.Dynamics.from_casadi(casadi.Function("f", [X, u], [X[:, 0]]), cache_dir=tmp_path)
    with pytest.raises(CasadiShapeError, match="expected 2 entries .* got 3"):
        metampc.Dynamics.from_casadi(casadi.Function("f", [x, u], [casadi.vertcat(x, u)]), cache_dir=tmp_path)
    sparse = casadi.SX.sym("s", casadi.Sparsity.triplet(3, 1, [0, 2], [0, 0]))
    with pytest.raises(CasadiShapeError, match="sparse"):
        metampc.Dynamics.from_casadi(casadi.Function("f", [sparse, u], [casadi.densify(sparse)]), cache_dir=tmp_path)
    mx, mu, mp = casadi.MX.sym("x", 2), casadi.MX.sym("u", 1), casadi.MX.sym("mass", 1)
    free = casadi.Function("f", [mx, mu], [mx * mp], {"allow_free": True})
    with pytest.raises(CasadiFreeSymbolsError, match="mass"):
        metampc.Dynamics.from_casadi(free, cache_dir=tmp_path)
    with pytest.raises(metampc.ConfigurationError, match="casadi.Function"):
        metampc.Dynamics.from_casadi(lambda x, u: x, cache_dir=tmp_path)
    # Each is a ConfigurationError, hence a ValueError.
    assert issubclass(CasadiShapeError, metampc.ConfigurationError) and issubclass(CasadiShapeError, ValueError)
    # Nothing was compiled for any of them.
    assert not list(tmp_path.glob("*.so"))


def test_from_c_and_from_library_check_shapes_against_the_given_dimensions(tmp_path):
    from metampc.casadi import FUNCTION, JACOBIAN, generate_c

    source = generate_c(cartpole_function())
    model = metampc.Dynamics.from_c(source, 4, 1, FUNCTION, JACOBIAN, cache_dir=tmp_path)
    np.testing.assert_array_equal(model(np.zeros(4), np.zeros(1)), np.zeros(4))
    with pytest.raises(metampc.ConfigurationError, match=r"input 0 \(x\).*expected 5 x 1"):
        metampc.Dynamics.from_c(source, 5, 1, FUNCTION, JACOBIAN, cache_dir=tmp_path)
    with pytest.raises(metampc.ConfigurationError, match="does not export `nope`"):
        metampc.Dynamics.from_c(source, 4, 1, "nope", cache_dir=tmp_path)
    with pytest.raises(metampc.ConfigurationError, match="casadi_int"):
        metampc.Dynamics.from_c(source, 4, 1, FUNCTION, int_width="i32", cache_dir=tmp_path)
    with pytest.raises(metampc.ConfigurationError, match="failed on"):
        metampc.Dynamics.from_c("not C", 4, 1, FUNCTION, cache_dir=tmp_path)
    lib = next(tmp_path.glob("*.so"))
    loaded = metampc.Dynamics.from_library(lib, 4, 1, FUNCTION, JACOBIAN)
    np.testing.assert_array_equal(loaded.jacobians(np.ones(4), np.ones(1))[1], model.jacobians(np.ones(4), np.ones(1))[1])


@pytest.mark.parametrize("how", ["no cc on the PATH", "invalid $CC"])
def test_without_a_compiler_the_model_falls_back_to_casadi_with_a_warning(tmp_path, monkeypatch, rng, how):
    if how == "no cc on the PATH":
        monkeypatch.delenv("CC", raising=False)
        monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    else:
        monkeypatch.setenv("CC", "/nonexistent/bin/cc")
    with pytest.warns(CasadiFallbackWarning, match="no usable C compiler.*GIL.*slower"):
        model = metampc.Dynamics.from_casadi(cartpole_function(), cache_dir=tmp_path)
    assert "callable" in repr(model)
    compare_models(model, metampc.Dynamics.cartpole(), 4, 1, rng, -10, 10)
    assert not list(tmp_path.glob("*.so"))


def test_the_compiler_identity_is_part_of_the_cache_key(tmp_path):
    cc = shutil.which("cc")
    assert cc is not None
    metampc.Dynamics.from_casadi(cartpole_function(), cache_dir=tmp_path)
    metampc.Dynamics.from_casadi(cartpole_function(), cache_dir=tmp_path, compiler=f"{cc} -w")
    assert len(list(tmp_path.glob("*.so"))) == 2
