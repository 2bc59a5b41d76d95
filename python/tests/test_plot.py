"""Figures: every function of metampc.plot draws from real (small) results and a recording."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import metampc  # noqa: E402
import metampc.plot  # noqa: E402


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    rec = tmp_path_factory.mktemp("rec")
    quad = metampc.Mlp([8, 64, 64, 64, 3], seed=0)
    short = {"trials": 2, "duration": 1.0}
    return {
        "vanderpol": metampc.run_vanderpol(metampc.Mlp([2, 64, 64, 1], seed=0), {"trials": 2, "duration": 2.0}),
        "cartpole": metampc.run_cartpole(metampc.Mlp([5, 64, 64, 64, 2], seed=0), dict(short, record_dir=str(rec))),
        "quadrotor_stabilization": metampc.run_quadrotor(metampc.QuadrotorTask.STABILIZE, quad, short),
        "quadrotor_tracking": metampc.run_quadrotor(metampc.QuadrotorTask.TRACK, quad, short),
    }


def test_paper_figures_are_written(results, tmp_path):
    files = metampc.plot.paper_figures(results, tmp_path)
    assert [f.name for f in files] == [
        "vanderpol.png", "cartpole.png", "quadrotor_stabilization_error.png",
        "quadrotor_tracking_error.png", "quadrotor_tracking_xz.png",
    ]
    for f in files:
        assert f.stat().st_size > 10_000 and f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figures_show_every_controller(results):
    fig = metampc.plot.quadrotor_errors(results["quadrotor_tracking"])
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert [label.split(" ")[0] for label in labels] == ["Nominal", "MLP", "MetaMLP"]
    data = fig.axes[0].get_lines()[0].get_ydata()
    np.testing.assert_allclose(data, results["quadrotor_tracking"]["controllers"][0]["error_curve_mean"])
    fig = metampc.plot.tracking(results["quadrotor_tracking"])
    assert len(fig.axes) == 3
    fig = metampc.plot.cartpole(results["cartpole"])
    assert len(fig.axes) == 4 and len(fig.axes[0].get_lines()) == 3 + 1


def test_recording_figure(results, tmp_path):
    path = results["cartpole"]["controllers"][1]["recording"]
    fig = metampc.plot.recording(path)
    fig.savefig(tmp_path / "rec.png")
    assert len(fig.axes) == 4 + 2
    assert (tmp_path / "rec.png").stat().st_size > 10_000
