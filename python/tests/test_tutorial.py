"""The tutorial notebook (``python/examples/your_robot.ipynb``) runs top to bottom at its reduced
size (``METAMPC_TUTORIAL_QUICK=1``) and produces what it promises: the comparison table, the
figure and a readable MCAP recording."""

import os
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("casadi")
pytest.importorskip("matplotlib")

import metampc  # noqa: E402

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "your_robot.ipynb"


def test_the_tutorial_runs_at_its_reduced_size(tmp_path, monkeypatch):
    monkeypatch.setenv("METAMPC_TUTORIAL_QUICK", "1")
    monkeypatch.setenv("METAMPC_TUTORIAL_OUT", str(tmp_path / "out"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    started = time.perf_counter()
    nbclient.NotebookClient(nb, timeout=110, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    seconds = time.perf_counter() - started
    assert seconds < 120, f"the quick notebook took {seconds:.0f} s"
    outputs = "\n".join(
        out.get("text", "") for cell in nb.cells if cell.cell_type == "code" for out in cell.get("outputs", [])
    )
    assert "Dynamics.compiled" in outputs, outputs
    for variant in ("nominal", "MLP", "MetaMLP"):
        assert f"\n{variant} " in outputs, outputs
    assert (tmp_path / "out" / "your_robot.png").stat().st_size > 0
    recording = metampc.read_recording(tmp_path / "out" / "your_robot_metamlp.mcap")
    steps = int(3.0 / 0.02)
    assert len(recording["/plant/state"]) == steps and len(recording["/mpc/prediction"]) == steps
    assert os.environ["METAMPC_TUTORIAL_QUICK"] == "1"


def test_the_recorder_writes_what_read_recording_reads_back(tmp_path):
    import numpy as np

    path = tmp_path / "run.mcap"
    with metampc.Recorder(path, {"system": "test"}) as rec:
        assert rec.path == str(path)
        for k in range(3):
            rec.state(0.02 * k, np.array([k, 0.0]))
            rec.control(0.02 * k, np.array([1.0]), saturated=k == 2)
            rec.reference(0.02 * k, np.zeros((4, 2)))
            rec.prediction(0.02 * k, np.zeros((5, 2)), np.zeros((4, 1)))
        with pytest.raises(metampc.BadInputError, match="t: expected a finite time"):
            rec.state(float("nan"), np.zeros(2))
    with pytest.raises(metampc.BadInputError, match="closed"):
        rec.state(1.0, np.zeros(2))
    recording = metampc.read_recording(path)
    assert [m["x"] for m in recording["/plant/state"]] == [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]
    assert [m["saturated"] for m in recording["/control"]] == [False, False, True]
    assert len(recording["/mpc/prediction"][0]["states"]) == 5
