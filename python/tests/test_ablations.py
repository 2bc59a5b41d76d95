"""The ablation study through Python, on a tiny configuration (not to reproduce numbers)."""

import tempfile

import pytest

import metampc

TINY = {
    "cartpole_data": {"episodes_per_task": 1, "duration": 1.0, "end_beyond": None},
    "cartpole_meta": {"iterations": 20},
    "cartpole": {"trials": 2, "duration": 2.0},
    "quadrotor_data": {"episodes_per_task": 1, "duration": 1.5},
    "quadrotor_meta": {"iterations": 20},
    "quadrotor_stabilization": {"trials": 1, "duration": 2.0},
    "quadrotor_tracking": {"trials": 1, "duration": 2.0},
}


def test_one_factor_per_row_with_every_controller():
    with tempfile.TemporaryDirectory() as cache:
        r = metampc.run_ablations(TINY, cache, factors=["default", "authors' tracking protocol"])
    rows = [(row["factor"], row["experiment"]) for row in r["rows"]]
    assert rows == [
        ("default", "cartpole"),
        ("default", "quadrotor_stabilization"),
        ("default", "quadrotor_tracking"),
        ("authors' tracking protocol", "quadrotor_tracking"),
    ]
    for row in r["rows"]:
        assert [c["controller"] for c in row["cells"]] == ["nominal", "mlp", "meta_mlp"]
        for c in row["cells"]:
            assert c["crashes"] >= 0 and c["mean"] >= 0.0 and c["median"] >= 0.0
        nominal, mlp, _ = row["cells"]
        assert nominal["acceptance"] is None and (mlp["acceptance"] is None or 0.0 <= mlp["acceptance"] <= 1.0)
    # The tracking protocol changes the tracking trials (their start and references).
    default_track, authors_track = r["rows"][2]["cells"][0], r["rows"][3]["cells"][0]
    assert default_track["mean"] != authors_track["mean"]
    assert "quadrotor_tracking" in r["table"] and "authors' tracking protocol" in r["table"]
    assert dict(r["factors"])["default"]


def test_an_unknown_factor_is_a_configuration_error():
    with pytest.raises(metampc.ConfigurationError, match="unknown factor"):
        metampc.run_ablations(TINY, factors=["no such factor"])
