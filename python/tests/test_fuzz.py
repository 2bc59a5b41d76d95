"""A bounded fuzz of the public API: shapes, dtypes, sizes, settings, corrupted files and call
orders drawn by hypothesis. Every call must return or raise one of the typed errors
(`MetampcError` subclasses, `ValueError`, `TypeError`): never a crash, a `PanicException`, an
untyped `RuntimeError` or a hang. Each test is capped (examples and a per-example deadline) so
that the file runs in well under a minute; findings are kept below as explicit regressions."""

import io
import math

import numpy as np
import pytest
import torch  # noqa: F401 - imported here, not in the first load_torch under a deadline
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import metampc

# Bounded: a handful of seconds per test on a loaded 2-core machine.
FUZZ = settings(max_examples=60, deadline=2000, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

TYPED = (metampc.MetampcError, ValueError, TypeError)


def typed(call):
    """Runs `call`; a typed error is fine, anything else fails the test."""
    try:
        return call()
    except TYPED:
        return None
    except BaseException as e:  # noqa: BLE001 - the failure being looked for
        if isinstance(e, (KeyboardInterrupt, SystemExit)):
            raise
        raise AssertionError(f"untyped {type(e).__module__}.{type(e).__name__}: {e}") from e


sizes = st.one_of(st.integers(-3, 70), st.integers(-2**70, 2**70), st.sampled_from([0, 1, 2**31, 2**63, 2**64]))
floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1e-300, 1e300]))
dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.bool_, np.complex128, np.uint16, object])
activations = st.one_of(st.sampled_from(["relu", "tanh", "silu", "softplus", "RELU", "", "gelu"]),
                        st.sampled_from(list(metampc.Activation.__dict__.values())), st.integers(), st.none())


def _array(shape, dtype, value):
    if dtype is object:
        return np.full(shape, value, dtype=object)
    with np.errstate(invalid="ignore", over="ignore"):  # nan or 1e300 cast to an integer dtype
        return np.full(shape, value if dtype is not np.bool_ else True).astype(dtype)


def arrays(max_dims=3, max_side=6):
    shape = st.lists(st.integers(0, max_side), max_size=max_dims)
    return st.tuples(shape, dtypes, floats).map(lambda t: _array(*t))


@FUZZ
@given(st.lists(sizes, max_size=5), activations, sizes)
def test_mlp_construction(layer_sizes, activation, seed):
    net = typed(lambda: metampc.Mlp(layer_sizes, activation=activation, seed=seed))
    if net is not None:
        assert net.layer_sizes == layer_sizes and net.params.shape == (net.num_params,)


@FUZZ
@given(arrays(), arrays(), st.integers(-2, 5))
def test_mlp_calls(x, y, steps):
    net = metampc.Mlp([3, 5, 2], seed=0)
    out = typed(lambda: net(x))
    if out is not None:
        assert out.shape == (len(x), 2) and np.isfinite(out).all()
    typed(lambda: net.backward(y))
    typed(lambda: net.loss(x, y))
    typed(lambda: net.loss_and_gradient(x, y))
    typed(lambda: net.input_jacobian(x))
    typed(lambda: net.set_params(x))
    report = typed(lambda: net.fit(metampc.Adam(1e-2), x, y, steps))
    if report is not None:
        assert report.steps == steps and np.isfinite(net.params).all()


@FUZZ
@given(floats, st.tuples(floats, floats), floats, floats, st.booleans())
def test_optimizer_settings(lr, betas, eps, weight_decay, decoupled):
    adam = typed(lambda: metampc.Adam(lr, betas, eps, weight_decay, decoupled))
    if adam is not None:
        params = np.ones(3)
        typed(lambda: adam.step(params, np.array([1.0, -1.0, 0.5])))
        assert np.isfinite(params).all()
    typed(lambda: metampc.Sgd(lr, momentum=betas[0], dampening=betas[1], weight_decay=weight_decay))
    typed(lambda: metampc.AdamConfig(lr=lr, betas=betas, eps=eps, weight_decay=weight_decay))


@FUZZ
@given(st.integers(-1, 8), st.integers(-1, 4), sizes, floats, sizes, arrays(1, 8), arrays(1, 4))
def test_ocp_construction(n, m, horizon, dt, substeps, q, r):
    typed(lambda: metampc.Ocp(n, m, q, r, horizon=horizon, dt=dt, rk4_substeps=substeps))


@FUZZ
@given(st.lists(st.sampled_from(["step", "prepare", "feedback", "solve", "initialize", "reference", "guess",
                                 "weights", "report"]), max_size=12),
       st.sampled_from([np.zeros(4), np.full(4, np.nan), np.ones(3), np.array([0.0, 0.0, 0.3, 0.0])]))
def test_solver_call_orders(calls, x):
    solver = metampc.RtiSolver(metampc.Ocp.paper_cartpole(), metampc.Dynamics.cartpole_nominal())
    actions = {
        "step": lambda: solver.step(x),
        "prepare": lambda: solver.prepare(),
        "feedback": lambda: solver.feedback(x),
        "solve": lambda: solver.solve(x),
        "initialize": lambda: solver.initialize(x, np.zeros(1)),
        "reference": lambda: solver.set_reference(x, np.zeros(1)),
        "guess": lambda: solver.set_initial_guess(np.tile(x, (21, 1)), np.zeros((20, 1))),
        "weights": lambda: solver.set_weights(np.zeros(3)),
        "report": lambda: solver.last_report,
    }
    for name in calls:
        out = typed(actions[name])
        if name in ("step", "feedback") and out is not None:
            assert out.shape == (1,) and np.isfinite(out).all()


@FUZZ
@given(junk=st.binary(max_size=600), position=st.integers(0, 599), byte=st.integers(0, 255))
def test_corrupted_files(tmp_path_factory, junk, position, byte):
    directory = tmp_path_factory.mktemp("fuzz")
    good = directory / "good.safetensors"
    metampc.Mlp([2, 3, 1], seed=0).save(good)
    data = bytearray(good.read_bytes())
    data[position % len(data)] = byte
    for name, content in [("flipped.safetensors", bytes(data)), ("junk.safetensors", junk),
                          ("truncated.safetensors", bytes(data[: position % len(data)]))]:
        path = directory / name
        path.write_bytes(content)
        loaded = typed(lambda: metampc.Mlp.load(path))
        if loaded is not None:
            assert np.isfinite(loaded.params).all()
        typed(lambda: metampc.Dataset.load(path))
        typed(lambda: metampc.read_recording(path))
        typed(lambda: metampc.load_torch(path))


keys = st.sampled_from(["trials", "duration", "dt", "k", "lr", "epochs_mlp", "x0", "horizon_steps", "nope",
                        "mu_true", "first_seed"])
values = st.one_of(floats, sizes, st.text(max_size=3), st.none(), st.lists(floats, max_size=3),
                   st.dictionaries(st.text(max_size=2), st.integers(), max_size=2))


@FUZZ
@given(st.dictionaries(keys, values, max_size=3))
def test_experiment_configs(overrides):
    # Only refused configurations run here (a valid one could run for long): one that is
    # accepted must get through validation, which `trials = 0` then stops.
    overrides = dict(overrides, trials=0) if "trials" not in overrides else overrides
    if overrides.get("trials") not in (0, None) and isinstance(overrides.get("trials"), int):
        overrides["trials"] = -1
    typed(lambda: metampc.run_vanderpol(metampc.Mlp([2, 64, 64, 1], seed=0), overrides))


@FUZZ
@given(st.lists(st.tuples(arrays(2, 5), arrays(2, 5)), max_size=3), st.lists(st.text(max_size=3), max_size=3))
def test_datasets(tasks, descriptions):
    data = typed(lambda: metampc.Dataset("fuzz", tasks, descriptions or None))
    if data is not None:
        buffer = io.BytesIO()
        assert len(data) == len(tasks) and buffer is not None


# Findings of the fuzz, kept as regressions.


@pytest.mark.parametrize("call", [
    lambda: metampc.Mlp([-1, 2]),
    lambda: metampc.Mlp([2**70, 2]),
    lambda: metampc.Mlp([2, 2], seed=-1),
    lambda: metampc.Mlp([2, 2], seed=2**64),
    lambda: metampc.Ocp(4, 1, np.ones(4), np.ones(1), horizon=-5),
    lambda: metampc.QpSettings(max_iterations=2**32),
    lambda: metampc.Mlp([3, 5, 2]).fit(metampc.Adam(1e-2), np.zeros((1, 3)), np.zeros((1, 2)), -1),
], ids=["negative width", "huge width", "negative seed", "seed above u64", "negative horizon",
        "u32 overflow", "negative steps"])
def test_out_of_range_integers_are_bad_input_not_overflow(call):
    """pyo3 raised a bare OverflowError (an ArithmeticError, outside the typed errors) for a
    negative or too large int where a size, seed or count is expected."""
    with pytest.raises(metampc.BadInputError, match=r"expected an integer from 0 to \d+, got -?\d+"):
        call()


def test_a_string_is_not_a_list_of_layer_sizes():
    with pytest.raises(TypeError, match="sequence of integers, got str"):
        metampc.Mlp("35")
