"""What each experiment needs, asked of the Rust side: the names, the initialization each
experiment starts from, the training keys, and a run by name that equals the experiment's own
run_* function."""

import json

import pytest

import metampc
from metampc.sweep import EXPERIMENTS


def test_the_four_experiments_in_the_papers_order():
    names = metampc.study_experiments()
    assert names == ["vanderpol", "cartpole", "quadrotor_stabilization", "quadrotor_tracking"]
    assert EXPERIMENTS == tuple(names)


def test_each_experiment_names_the_init_it_starts_from():
    assert [metampc.experiment_init(e) for e in metampc.study_experiments()] == [
        "vanderpol",
        "cartpole",
        "quadrotor",
        "quadrotor",
    ]
    own = {"tracking_init": "own"}
    assert metampc.experiment_init("quadrotor_tracking", own) == "quadrotor_tracking"
    assert metampc.experiment_init("quadrotor_stabilization", own) == "quadrotor"


def test_unknown_names_and_keys_are_configuration_errors():
    with pytest.raises(metampc.ConfigurationError, match="pendulum"):
        metampc.experiment_init("pendulum")
    with pytest.raises(metampc.ConfigurationError, match="vdp"):
        metampc.training_key("vdp")
    with pytest.raises(metampc.ConfigurationError, match="no_such_key"):
        metampc.experiment_init("cartpole", {"no_such_key": 1})


def test_a_training_key_follows_the_training_settings_only():
    systems = ["vanderpol", "cartpole", "quadrotor", "quadrotor_tracking"]
    keys = {s: metampc.training_key(s) for s in systems}
    assert len(set(keys.values())) == 4 and all(len(k) == 16 for k in keys.values())
    # An experiment's own settings train nothing.
    trials = {"cartpole": {"trials": 3}, "vdp": {"trials": 2}}
    assert {s: metampc.training_key(s, trials) for s in systems} == keys
    # A MAML setting changes its own training only.
    meta = {"quadrotor_meta": {"iterations": 7}}
    changed = {s for s in systems if metampc.training_key(s, meta) != keys[s]}
    assert changed == {"quadrotor"}


def test_a_run_by_name_equals_the_experiments_own_run():
    init = metampc.Mlp([2, 64, 64, 1], seed=3)
    vdp = {"trials": 1, "duration": 2.0}
    by_name = metampc.run_experiment("vanderpol", init, {"vdp": vdp})
    assert json.dumps(by_name, sort_keys=True) == json.dumps(metampc.run_vanderpol(init, vdp), sort_keys=True)
    with pytest.raises(metampc.ConfigurationError, match="experiment"):
        metampc.run_experiment("pendulum", init)
