"""Issue 22's crashing calls, each a regression test: every one aborted the process, panicked
across the boundary, hung, or was silently accepted before. Each now raises a typed error (the
size limits are in `metampc_core::limits`, listed in docs/decisions.md). The calls that used to
abort or hang run in a forked child with a timeout, so a regression fails the test instead of
killing the run."""

import json
import multiprocessing as mp
import os
import struct
import warnings

import numpy as np
import pytest

import metampc
from metampc import ConfigurationError, MetampcError

CTX = mp.get_context("fork")


def _child(call, queue):
    try:
        call()
        queue.put(("returned", ""))
    except MetampcError as e:
        queue.put((type(e).__name__, str(e)))
    except BaseException as e:  # noqa: BLE001 - anything else is the failure being looked for
        queue.put(("untyped " + type(e).__name__, str(e)))


def outcome(call, timeout=20.0):
    """What `call()` does in a forked child: the name of the metampc error it raises,
    'returned', 'untyped <Exception>', 'killed by signal N' or 'hang'."""
    queue = CTX.Queue()
    child = CTX.Process(target=_child, args=(call, queue))
    child.start()
    child.join(timeout)
    if child.is_alive():
        child.kill()
        child.join()
        return "hang", ""
    if child.exitcode != 0:
        return f"killed by signal {-child.exitcode}", ""
    return queue.get(timeout=5)


def refused(call, kind="ConfigurationError", text=None):
    name, message = outcome(call)
    assert name == kind, f"{name}: {message}"
    if text is not None:
        assert text in message, message
    assert "internal error" not in message, message


def mlp(sizes=(3, 8, 2)):
    return metampc.Mlp(list(sizes), seed=0)


def forged_weights(path, layer_sizes):
    """A 600-byte safetensors file whose metadata claims `layer_sizes`."""
    tensors = {"0.weight": [2, 3], "0.bias": [2]}
    header, offset, payload = {}, 0, b""
    for name, shape in tensors.items():
        size = 8 * int(np.prod(shape))
        header[name] = {"dtype": "F64", "shape": shape, "data_offsets": [offset, offset + size]}
        offset += size
        payload += b"\0" * size
    header["__metadata__"] = {"layer_sizes": layer_sizes, "activation": "relu"}
    text = json.dumps(header).encode()
    path.write_bytes(struct.pack("<Q", len(text)) + text + payload)


def test_weights_files_claiming_huge_networks_are_refused(tmp_path):
    for sizes in ["[8, 1000000, 1000000, 1000000, 3]", "[3, 18446744073709551615, 2]", "[3, 1000, 2]"]:
        path = tmp_path / "w.safetensors"
        forged_weights(path, sizes)
        name, message = outcome(lambda: metampc.Mlp.load(path))
        assert name in ("ConfigurationError", "WeightsFileError", "BadInputError"), f"{sizes}: {name} {message}"
        name, _ = outcome(lambda: mlp((3, 2)).load_weights(path))
        assert name in ("ConfigurationError", "WeightsFileError", "BadInputError"), sizes


def test_weights_format_key_is_honoured(tmp_path):
    path = tmp_path / "w.safetensors"
    mlp().save(path)
    raw = path.read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    header["__metadata__"]["format"] = "metampc-mlp/9"
    text = json.dumps(header).encode()
    path.write_bytes(struct.pack("<Q", len(text)) + text + raw[8 + n :])
    with pytest.raises(metampc.WeightsFileError, match="metampc-mlp/9"):
        metampc.Mlp.load(path)


def test_saves_replace_only_regular_files(tmp_path):
    with pytest.raises(metampc.MetampcIOError, match="not a regular file"):
        mlp().save(tmp_path)
    with pytest.raises(metampc.MetampcIOError, match="character device"):
        mlp().save("/dev/null")
    with pytest.raises(metampc.MetampcIOError):
        mlp().save(tmp_path / "missing" / "w.safetensors")
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")


def test_sizes_from_callers_are_bounded():
    refused(lambda: metampc.Mlp([3, 10**9, 2]), text="MAX_LAYER_WIDTH")
    refused(lambda: metampc.Ocp(10**6, 1, np.ones(10**6), np.ones(1)), text="MAX_DIM")
    refused(lambda: metampc.Ocp(2, 1, np.ones(2), np.ones(1), horizon=10**9), text="MAX_HORIZON")
    refused(lambda: metampc.Ocp(2, 1, np.ones(2), np.ones(1), horizon=2**63), text="MAX_HORIZON")
    refused(lambda: metampc.Maml(mlp(), tasks_per_batch=10**9), text="MAX_COUNT")
    refused(lambda: metampc.Maml(mlp(), threads=2**63), text="MAX_THREADS")
    refused(lambda: metampc.AdapterConfig(buffer_capacity=10**12), text="MAX_COUNT")
    x, y = np.zeros((4, 3)), np.zeros((4, 2))
    refused(lambda: mlp().fit(metampc.Adam(), x, y, steps=10**9), text="MAX_ITERATIONS")
    d = metampc.Dynamics.cartpole()
    refused(lambda: d.rk4_step(np.zeros(4), np.zeros(1), 0.02, substeps=10**9), text="MAX_SUBSTEPS")


def test_newest_samples_of_an_empty_buffer():
    adapter = metampc.Adapter(metampc.Dynamics.cartpole(), mlp((5, 8, 2)), 0.02, rows=[1, 3])
    x, y = adapter.newest_samples(10**9)
    assert x.shape == (0, 5) and y.shape == (0, 2)


def test_plants_refuse_empty_input_boxes():
    refused(lambda: metampc.Plant.analytic_cartpole(force_limit=-1.0))
    refused(lambda: metampc.Plant.analytic_cartpole(force_limit=float("nan")))
    refused(lambda: metampc.Plant.from_dynamics(metampc.Dynamics.cartpole(), [5.0], [1.0]))
    box = {"state_lower": [float("nan")] * 6, "state_upper": [1.0] * 6}
    refused(lambda: metampc.Plant.analytic_quadrotor(settings=metampc.PlantSettings(**box)))


def test_configs_are_validated_in_depth():
    vdp = mlp((2, 8, 1))
    refused(lambda: metampc.run_vanderpol(vdp, {"horizon_steps": 0}))
    refused(lambda: metampc.run_vanderpol(vdp, {"duration": 1e308}))
    refused(lambda: metampc.run_vanderpol(vdp, {"duration": -1.0}))
    refused(lambda: metampc.run_vanderpol(vdp, {"trials": 0}))
    refused(lambda: metampc.run_vanderpol(vdp, {"label_noise_std": -1.0}))
    refused(lambda: metampc.run_vanderpol(vdp, {"dt": float("nan")}))
    cp = mlp((5, 8, 2))
    refused(lambda: metampc.run_cartpole(cp, {"success_norm": -1.0}))
    refused(lambda: metampc.run_cartpole(cp, {"duration": 0.0}))
    refused(lambda: metampc.run_cartpole(cp, {"mpc": {"qp": {"tolerance": 1e308}}}))
    refused(lambda: metampc.run_cartpole(cp, {"controllers": [{"variant": "nominal", "every_step": False, "colour": 1}]}),
            text="controllers[0].colour")
    refused(lambda: metampc.collect_van_der_pol_dataset({"duration": 1e308}))
    refused(lambda: metampc.collect_van_der_pol_dataset({"noise_std": 1e308}))
    refused(lambda: metampc.collect_cartpole_dataset({"end_beyond": {"index": 99, "limit": 1.0}}), text="end_beyond.index")
    refused(lambda: metampc.collect_cartpole_dataset(tasks=[{"cart_mass": 1.0, "pole_mass": 0.1, "half_length": 0.5, "gravity": 9.81, "wheels": 4}]), text="wheels")
    data = metampc.Dataset("vanderpol", [(np.zeros((4, 2)), np.zeros((4, 1)))])
    refused(lambda: metampc.meta_train("vanderpol", data, {"layer_sizes": []}, cache_dir="/tmp/none"))


def test_zero_width_datasets_are_refused():
    refused(lambda: metampc.Dataset("x", [(np.zeros((4, 0)), np.zeros((4, 1)))]), kind="BadInputError")


def test_malformed_recordings_are_errors(tmp_path):
    path = tmp_path / "r.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + b"\x01" + struct.pack("<Q", 2**64 - 1) + b"\0" * 16)
    name, message = outcome(lambda: metampc.read_recording(path))
    assert name == "MetampcIOError", f"{name}: {message}"


def test_python_models_returning_nan_get_a_typed_error():
    nan_model = metampc.Dynamics.from_callable(lambda x, u: np.full(2, np.nan), 2, 1)
    with pytest.raises(metampc.BadInputError, match="non-finite"):
        nan_model(np.zeros(2), np.zeros(1))


def test_optimizer_steps_that_would_overflow_are_refused():
    params = np.array([-1e308, 1e308, 1.0])
    before = params.copy()
    for optimizer in [metampc.Adam(lr=1e10), metampc.Sgd(lr=1e10, momentum=0.9)]:
        with pytest.raises(metampc.BadInputError, match="overflow"):
            optimizer.step(params, np.array([1e308, -1e308, 3.0]))
        np.testing.assert_array_equal(params, before)


def test_sweep_refuses_bad_spaces_and_outputs(tmp_path):
    with pytest.raises(ConfigurationError, match="strings"):
        metampc.run_sweep({5: [1]})
    with pytest.raises(metampc.MetampcIOError, match="directory"):
        metampc.run_sweep({"vdp.trials": [1]}, experiments=["vanderpol"], output=tmp_path)


COMPLEX_SCALARS = [0.1 + 0.5j, 0.1 + 0j, np.complex128(0.1 + 0.5j), np.complex64(0.1), np.array(0.1 + 0.5j)]


@pytest.mark.parametrize("value", COMPLEX_SCALARS, ids=repr)
def test_complex_scalars_are_refused_where_reals_are_expected(value):
    """numpy's float() of a complex keeps the real part with only a ComplexWarning: each real
    parameter refuses a complex value instead, naming what it expected and what it got."""
    cartpole = metampc.Dynamics.cartpole_nominal()
    calls = {
        "Adam lr": lambda: metampc.Adam(value),
        "Adam betas": lambda: metampc.Adam(1e-3, betas=(0.9, value)),
        "Adam.lr =": lambda: setattr(metampc.Adam(1e-3), "lr", value),
        "AdamConfig lr": lambda: metampc.AdamConfig(lr=value),
        "UpdateSchedule.period": lambda: metampc.UpdateSchedule.period(value),
        "Loss.huber": lambda: metampc.Loss.huber(value),
        "rk4_step dt": lambda: cartpole.rk4_step(np.zeros(4), np.zeros(1), value),
        "PlantSettings control_rate": lambda: metampc.PlantSettings(control_rate=value),
        "PlantSettings noise_std": lambda: metampc.PlantSettings(noise_std=[0.1, value, 0.1, 0.1]),
        "PlantSettings.replace control_rate": lambda: metampc.PlantSettings().replace(control_rate=value),
        "PlantSettings.replace state_lower": lambda: metampc.PlantSettings().replace(state_lower=[value, 0.0]),
        "RtiSettings step_budget": lambda: metampc.RtiSettings(step_budget=value),
        "RtiSettings.replace step_budget": lambda: metampc.RtiSettings().replace(step_budget=value),
        "QpSettings tolerance": lambda: metampc.QpSettings(tolerance=value),
        "Ocp dt": lambda: metampc.Ocp(4, 1, np.ones(4), np.ones(1), dt=value),
    }
    for what, call in calls.items():
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a ComplexWarning would mean it was converted
            with pytest.raises(TypeError) as caught:
                call()
        message = str(caught.value)
        assert "expected" in message and "real" in message and "complex" in message, (what, message)
        assert type(value).__name__ in message, (what, message)


@pytest.mark.parametrize("values", [np.array([1.0 + 1e-9j, 2.0]), np.array([1.0, 2.0], dtype=np.complex64),
                                    [1.0, 2.0j], [[1.0 + 0j, 2.0]]], ids=repr)
def test_complex_arrays_are_refused_where_reals_are_expected(values):
    net = metampc.Mlp([2, 4, 1], seed=0)
    flat = np.asarray(values).ravel()
    for what, call in {
        "Mlp forward": lambda: net(np.reshape(flat, (1, 2))),
        "Mlp forward (as given)": lambda: net(values if np.ndim(values) == 2 else [list(values)]),
        "Mlp.set_params": lambda: net.set_params(np.resize(flat, net.num_params)),
        "Ocp state_weight": lambda: metampc.Ocp(2, 1, values if np.ndim(values) == 1 else flat, np.ones(1)),
        "Dynamics call": lambda: metampc.Dynamics.van_der_pol(0.5)(flat),
    }.items():
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with pytest.raises((TypeError, ValueError)) as caught:
                call()
        message = str(caught.value)
        assert "complex" in message and ("float64" in message or "real" in message), (what, message)
