"""progress= reaches Python: a callable sees every stage run to its total (from the Rust worker
threads), messages go through Python, an exception it raises comes back to the caller, and True
draws tqdm bars (off when neither a terminal nor a notebook)."""

import tempfile
import threading

import pytest

import metampc
from metampc.progress import TqdmProgress


class Recorder:
    def __init__(self) -> None:
        self.updates: list[tuple[str, int, int, dict[str, float]]] = []
        self.messages: list[str] = []
        self.threads: set[int] = set()

    def __call__(self, stage: str, done: int, total: int, metrics: dict[str, float]) -> None:
        self.updates.append((stage, done, total, metrics))
        self.threads.add(threading.get_ident())

    def message(self, text: str) -> None:
        self.messages.append(text)


def small_data() -> metampc.Dataset:
    return metampc.collect_cartpole_dataset({"episodes_per_task": 1, "duration": 1.0}, metampc.cartpole_tasks()[::4])


def test_a_callable_sees_meta_training_run_to_its_total():
    rec = Recorder()
    config = {"iterations": 300, "layer_sizes": [5, 32, 32, 2], "k": 20}
    with tempfile.TemporaryDirectory() as cache:
        metampc.meta_train("progress", small_data(), config, cache, progress=rec)
        assert rec.updates[-1][:3] == ("meta-training progress", 300, 300)
        assert all("meta-loss" in m for *_, m in rec.updates)
        assert [d for _, d, _, _ in rec.updates] == sorted(d for _, d, _, _ in rec.updates)
        assert any("trained in" in m for m in rec.messages)
        # The second call hits the cache, and says so.
        again = Recorder()
        metampc.meta_train("progress", small_data(), config, cache, progress=again)
        assert not again.updates and any("cached" in m for m in again.messages)


def test_trials_report_each_finished_trial():
    rec = Recorder()
    meta = metampc.Mlp([5, 64, 64, 64, 2], seed=0)
    metampc.run_cartpole(meta, {"trials": 3, "duration": 0.5}, progress=rec)
    done = sorted(d for _, d, _, _ in rec.updates)
    assert done == list(range(1, 10)) and {s for s, *_ in rec.updates} == {"trials cartpole"}
    assert {t for _, _, t, _ in rec.updates} == {9}


def test_an_exception_in_the_callable_is_raised_after_the_run():
    def boom(stage: str, done: int, total: int, metrics: dict[str, float]) -> None:
        raise KeyError("from the callback")

    meta = metampc.Mlp([5, 64, 64, 64, 2], seed=0)
    with pytest.raises(KeyError, match="from the callback"):
        metampc.run_cartpole(meta, {"trials": 2, "duration": 0.2}, progress=boom)


def test_true_and_false_and_bad_values():
    meta = metampc.Mlp([5, 64, 64, 64, 2], seed=0)
    metampc.run_cartpole(meta, {"trials": 1, "duration": 0.2}, progress=True)
    metampc.run_cartpole(meta, {"trials": 1, "duration": 0.2}, progress=False)
    with pytest.raises(metampc.BadInputError, match="progress: expected a bool or a callable"):
        metampc.run_cartpole(meta, {"trials": 1, "duration": 0.2}, progress=3)


def test_tqdm_bars_follow_the_reports(capsys):
    bars = TqdmProgress(enabled=True)
    bars("data cartpole", 2, 4, {})
    bars("data cartpole", 1, 4, {})  # out of order, from another thread: ignored
    assert bars._bars["data cartpole"].n == 2
    bars("data cartpole", 4, 4, {"loss": 0.5})
    assert bars._bars["data cartpole"].disable or bars._bars["data cartpole"].n == 4
    bars.message("hello")
    assert "hello" in capsys.readouterr().err
    quiet = TqdmProgress(enabled=False)
    quiet("x", 1, 2, {})
    assert not quiet._bars
