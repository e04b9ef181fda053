"""quad-train --hyperparams: entries of the task's hyperparameter file replaced for one run, by name."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("stable_baselines3")

from training.hyperparams import apply_hyperparams, parse_hyperparams  # noqa: E402
from training.train import load_config  # noqa: E402


def test_a_changed_hyperparameter_replaces_only_its_entry_and_leaves_the_file_as_it_was():
    cfg = load_config("velocity_hard")
    new = apply_hyperparams(cfg, "ppo", parse_hyperparams(["policy_kwargs.log_std_init=-2", "learning_rate=1e-4"]))
    assert new["ppo"]["policy_kwargs"] == {**cfg["ppo"]["policy_kwargs"], "log_std_init": -2}
    assert new["ppo"]["learning_rate"] == 1e-4 and cfg["ppo"]["learning_rate"] == 3e-4  # a copy
    assert {k: v for k, v in new["ppo"].items() if k not in ("policy_kwargs", "learning_rate")} == \
        {k: v for k, v in cfg["ppo"].items() if k not in ("policy_kwargs", "learning_rate")}
    assert new["sac"] == cfg["sac"]


def test_values_are_read_as_json_and_otherwise_kept_as_text():
    assert parse_hyperparams(["a=[64, 64]", "b=true", "c=tanh", "d=2"]) == {"a": [64, 64], "b": True, "c": "tanh",
                                                                              "d": 2}


@pytest.mark.parametrize("items, message", [
    (["learning_rate"], "entries are KEY=VALUE, got 'learning_rate'"),
    (["=3"], "entries are KEY=VALUE"),
    (["n_steps=8", "n_steps=16"], "repeats 'n_steps'"),
])
def test_a_malformed_entry_is_refused_naming_it(items, message):
    with pytest.raises(ValueError, match=message):
        parse_hyperparams(items)


@pytest.mark.parametrize("key, message", [
    ("learning_rat", "ppo has no entry 'learning_rat'"),
    ("policy_kwargs.log_std", "ppo.policy_kwargs has no entry 'log_std'"),
    ("learning_rate.x", "ppo.learning_rate has no entry 'x'"),
])
def test_a_key_the_file_does_not_have_is_refused_naming_where_it_looked(key, message):
    with pytest.raises(ValueError, match=message):
        apply_hyperparams(load_config("velocity_hard"), "ppo", {key: 1})


def test_a_run_trains_with_its_changed_hyperparameters_and_records_them(tmp_path):
    from stable_baselines3 import PPO

    from training.train import train

    run = train("flat", "ppo", 64, 1, tmp_path / "run", seed=0, progress=False, checkpoint_every=100_000,
                eval_every=100_000, n_steps=64, hyperparams={"policy_kwargs.log_std_init": -2.5, "n_epochs": 1})
    meta = json.loads((run / "run.json").read_text())
    assert meta["hyperparams"] == {"policy_kwargs.log_std_init": -2.5, "n_epochs": 1}
    assert meta["config"]["ppo"]["n_epochs"] == 1 and meta["config"]["ppo"]["policy_kwargs"]["log_std_init"] == -2.5
    model = PPO.load(str(run / "model.zip"))
    assert model.n_epochs == 1
    assert float(model.policy.log_std.detach().mean()) == pytest.approx(-2.5, abs=0.01)  # one short update
