"""Experiment bindings: configurations, datasets, data collection, cached meta-training, the
experiments, MCAP recordings, and a small cart-pole experiment run from Python and from the
Rust example with identical results."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import metampc

ROOT = Path(__file__).resolve().parents[2]
SMALL_META = {"iterations": 30, "layer_sizes": [5, 32, 32, 2]}


def test_paper_config_is_the_spec():
    c = metampc.paper_config()
    assert c["cartpole"]["trials"] == 100 and c["quadrotor_stabilization"]["trials"] == 20
    assert c["vdp"]["trials"] == 10
    assert c["cartpole_meta"]["layer_sizes"] == [5, 64, 64, 64, 2]
    assert c["quadrotor_meta"]["layer_sizes"] == [8, 64, 64, 64, 3]
    adaptation = c["cartpole"]["adaptation"]
    assert adaptation["schedule"] == {"period": 0.2} and adaptation["mode"] == "inline"
    assert (adaptation["epochs"], adaptation["batch_size"], adaptation["buffer_capacity"]) == (20, 20, 200)
    assert adaptation["optimizer"]["lr"] == 1e-3 and adaptation["loss"] == "mse"
    assert c["quadrotor_stabilization"]["adaptation"]["schedule"] == {"period": 0.5}
    assert c["quadrotor_stabilization"]["adaptation"]["batch_size"] == 32


def test_gravity_is_an_experiment_setting():
    """`gravity` (9.81 by default; the authors' PyBullet uses 9.8) changes the plant, the nominal
    model and the hover reference together: the nominal MPC's result moves with it, and a
    non-finite value is refused."""
    c = metampc.paper_config()
    assert all(c[k]["gravity"] == 9.81 for k in ("cartpole", "quadrotor_stabilization", "quadrotor_tracking"))
    meta = metampc.Mlp([8, 64, 64, 64, 3], seed=0)
    run = {"trials": 1, "duration": 1.0, "controllers": [{"variant": "nominal", "every_step": False}]}
    standard = metampc.run_quadrotor(metampc.QuadrotorTask.STABILIZE, meta, run)
    lighter = metampc.run_quadrotor(metampc.QuadrotorTask.STABILIZE, meta, {**run, "gravity": 6.0})
    err = lambda r: r["controllers"][0]["mean_position_error"]["mean"]
    assert err(standard) == err(metampc.run_quadrotor(metampc.QuadrotorTask.STABILIZE, meta, {**run, "gravity": 9.81}))
    assert err(lighter) != err(standard)
    with pytest.raises(ValueError):
        metampc.run_quadrotor(metampc.QuadrotorTask.STABILIZE, meta, {**run, "gravity": float("nan")})


def test_partial_configs_merge_and_unknown_keys_are_refused():
    meta = metampc.Mlp([5, 64, 64, 64, 2], seed=0)
    with pytest.raises(metampc.ConfigurationError, match="unknown configuration key `trails`"):
        metampc.run_cartpole(meta, {"trails": 3})
    with pytest.raises(metampc.ConfigurationError, match="adaptation.rate"):
        metampc.run_cartpole(meta, {"adaptation": {"rate": 3}})
    with pytest.raises(metampc.ConfigurationError):
        metampc.run_cartpole(meta, {"trials": "three"})


def small_dataset():
    tasks = metampc.cartpole_tasks()[::4]
    return metampc.collect_cartpole_dataset({"episodes_per_task": 1, "duration": 1.0}, tasks), tasks


def test_dataset_collection_save_load(tmp_path):
    data, tasks = small_dataset()
    assert data.system == "cartpole" and len(data) == len(tasks) and (data.input_dim, data.target_dim) == (5, 2)
    assert data.total_samples == len(tasks) * 50
    x, y = data.task(1)
    assert x.shape == (50, 5) and y.shape == (50, 2) and np.all(np.isfinite(y))
    assert json.loads(data.description(1))["cart_mass"] == pytest.approx(tasks[1]["cart_mass"])
    path = tmp_path / "data.safetensors"
    data.save(path)
    back = metampc.Dataset.load(path)
    assert back.fingerprint == data.fingerprint
    np.testing.assert_array_equal(back.task(2)[1], data.task(2)[1])
    import safetensors.numpy

    raw = safetensors.numpy.load_file(str(path))
    np.testing.assert_array_equal(raw["task001.inputs"], x)
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(metampc.MetampcError):
        metampc.Dataset.load(path)
    own = metampc.Dataset("mine", [(np.zeros((3, 2)), np.ones((3, 1)))])
    assert own.total_samples == 3
    with pytest.raises(metampc.BadInputError, match=r"expected shape \(3, 1\)"):
        metampc.Dataset("mine", [(np.zeros((3, 2)), np.ones((4, 1)))])


def test_meta_training_is_cached(tmp_path):
    data, _ = small_dataset()
    mlp, first = metampc.meta_train("cartpole", data, SMALL_META, cache_dir=tmp_path)
    assert not first["cached"] and np.isfinite(first["final_meta_loss"])
    assert mlp.layer_sizes == [5, 32, 32, 2]
    again, second = metampc.meta_train("cartpole", data, SMALL_META, cache_dir=tmp_path)
    assert second["cached"] and second["path"] == first["path"]
    np.testing.assert_array_equal(again.params, mlp.params)
    _, third = metampc.meta_train("cartpole", data, dict(SMALL_META, seed=1), cache_dir=tmp_path)
    assert not third["cached"]


def test_van_der_pol_experiment():
    meta = metampc.Mlp([2, 64, 64, 1], seed=0)
    r = metampc.run_vanderpol(meta, {"trials": 2, "duration": 3.0})
    assert [v["variant"] for v in r["variants"]] == ["nominal", "mlp", "meta_mlp"]
    assert all(np.isfinite(v["rmse"]["mean"]) for v in r["variants"])
    assert len(r["example_truth"]) == 151


def test_recording_is_written_and_readable(tmp_path):
    meta = metampc.Mlp([8, 64, 64, 64, 3], seed=0)
    config = {"trials": 1, "duration": 1.0, "record_dir": str(tmp_path),
              "controllers": [{"variant": "mlp", "every_step": False}]}
    r = metampc.run_quadrotor(metampc.QuadrotorTask.TRACK, meta, config)
    path = r["controllers"][0]["recording"]
    rec = metampc.read_recording(path)
    assert set(rec) == {"/plant/state", "/plant/measurement", "/control", "/reference", "/mpc/prediction", "/mpc/status", "/adaptation"}
    assert len(rec["/control"]) == 50 and len(rec["/mpc/prediction"][0]["states"]) == 21
    assert any(m["loss_after"] is not None for m in rec["/adaptation"])
    with pytest.raises(metampc.MetampcIOError):
        metampc.read_recording(tmp_path / "missing.mcap")


def rust_example() -> list[str]:
    """The compiled cartpole example (built by the test command), or cargo run."""
    built = ROOT / "target" / "release" / "examples" / "cartpole"
    if built.exists():
        return [str(built)]
    if shutil.which("cargo") is None:
        pytest.skip("neither the built example nor cargo is available")
    return ["cargo", "run", "--quiet", "--release", "--example", "cartpole", "--"]


def test_small_cartpole_experiment_matches_the_rust_example(tmp_path):
    data, _ = small_dataset()
    meta, _ = metampc.meta_train("cartpole", data, dict(SMALL_META, layer_sizes=[5, 64, 64, 64, 2]), cache_dir=tmp_path)
    ours = metampc.run_cartpole(meta, {"trials": 3, "duration": 3.0})
    weights = tmp_path / "meta.safetensors"
    meta.save(weights)
    out = tmp_path / "rust.json"
    cmd = rust_example() + ["--trials", "3", "--duration", "3", "--meta-init", str(weights), "--json", str(out)]
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, env=dict(os.environ, RAYON_NUM_THREADS="2"))
    theirs = json.loads(out.read_text())
    assert [c["controller"] for c in ours["controllers"]] == ["nominal", "mlp", "meta_mlp"]
    for a, b in zip(ours["controllers"], theirs["controllers"]):
        assert a["controller"] == b["controller"]
        for ta, tb in zip(a["trials"], b["trials"]):
            assert ta["seed"] == tb["seed"]
            assert ta["stabilized_at"] == tb["stabilized_at"]
            assert ta["mean_position_error"] == tb["mean_position_error"]
        assert a["example_states"] == b["example_states"]
