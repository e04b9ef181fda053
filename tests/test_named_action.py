"""The warm start of the residual policy (quad-train --init-action): parsed by name, set as the policy's mean."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from training.named_action import named_action_vector, parse_named_action  # noqa: E402


def test_a_warm_start_is_read_by_knob_name_in_the_action_tables_order_and_the_other_knobs_stay_zero():
    parsed = parse_named_action(" torso_stiffness=1, period=-1 ,swing_apex=-0.5", "trot")
    assert list(parsed) == ["torso_stiffness", "swing_apex", "period"]  # the table's order
    a = named_action_vector(parsed, "trot")
    assert a.dtype == np.float32 and a.shape == (11,)
    assert a[5] == 1.0 and a[7] == -0.5 and a[10] == -1.0 and np.count_nonzero(a) == 3


@pytest.mark.parametrize("text, gait, message", [
    ("period=-1", "walk", "unknown knob 'period' of the walk action table"),
    ("period=-1,period=0", "trot", "repeats 'period'"),
    ("period=-1.5", "trot", "period=-1.5: actions lie in [-1, 1]"),
    ("period=fast", "trot", "'fast' is not a number"),
    ("period", "trot", "entries are NAME=VALUE, got 'period'"),
    ("period=nan", "trot", "actions lie in [-1, 1]"),
    ("period=0", "gallop", "unknown gait 'gallop'"),
])
def test_a_bad_warm_start_is_refused_naming_the_entry(text, gait, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_named_action(text, gait)


def test_a_named_action_given_as_a_dict_with_a_knob_of_another_table_is_refused_not_dropped():
    with pytest.raises(ValueError, match=r"unknown knobs \['period'\] of the walk action table"):
        named_action_vector({"period": -1.0, "torso_dz": 1.0}, "walk")


def test_a_table_with_an_extra_knob_names_it_last_and_the_gaits_own_table_refuses_it():
    parsed = parse_named_action("command_accel=0.5,period=-0.75", "trot", table="trot_wide_accel")
    assert list(parsed) == ["period", "command_accel"]
    a = named_action_vector(parsed, "trot", table="trot_wide_accel")
    assert a.shape == (12,) and a[10] == -0.75 and a[11] == 0.5
    held = {"torso_dx": 0.0, "command_accel": 0.25}
    assert named_action_vector({"period": -1.0}, "trot", held, table="trot_wide_accel").shape == (10,)
    with pytest.raises(ValueError, match=r"unknown knob 'command_accel' of the trot action table"):
        parse_named_action("command_accel=0.5", "trot")
    with pytest.raises(ValueError, match=r"unknown knobs \['command_accel'\] of the trot action table"):
        named_action_vector({"command_accel": 0.5}, "trot", table="trot_wide")
    with pytest.raises(ValueError, match=r"names \['command_accel'\], which --hold-knobs holds"):
        named_action_vector({"command_accel": 0.5}, "trot", held, table="trot_wide_accel")


def test_a_warm_started_run_begins_at_its_mean_action_and_records_it(tmp_path):
    import torch
    from stable_baselines3 import PPO

    from training.train import train

    init = parse_named_action("period=-1,swing_apex=-1,torso_stiffness=1", "trot")
    run = train("velocity", "ppo", 64, 1, tmp_path / "run", seed=0, progress=False, checkpoint_every=100_000,
                eval_every=100_000, n_steps=64, env="residual", gait="trot", init_action=init)
    assert json.loads((run / "run.json").read_text())["init_action"] == init
    model = PPO.load(str(run / "model.zip"))
    bias = model.policy.action_net.bias.detach().numpy()
    # One PPO update of 10 Adam steps at 3e-4 moves a bias by at most 3e-3.
    np.testing.assert_allclose(bias, named_action_vector(init, "trot"), atol=4e-3)
    obs = torch.zeros((1, model.observation_space.shape[0]))
    with torch.no_grad():
        mean = model.policy.get_distribution(obs).distribution.mean.numpy()[0]
    np.testing.assert_allclose(mean, named_action_vector(init, "trot"), atol=0.02)  # the weights' part is tiny at 0


def test_a_run_without_a_warm_start_begins_at_zero_the_analytic_controller(tmp_path):
    from stable_baselines3 import PPO

    from training.train import train

    run = train("flat", "ppo", 64, 1, tmp_path / "run", seed=0, progress=False, checkpoint_every=100_000,
                eval_every=100_000, n_steps=64)
    assert "init_action" not in json.loads((run / "run.json").read_text())
    assert np.abs(PPO.load(str(run / "model.zip")).policy.action_net.bias.detach().numpy()).max() < 4e-3


def test_a_per_knob_initial_noise_sets_only_the_named_knobs_log_std_and_is_recorded(tmp_path):
    from stable_baselines3 import PPO

    from training.named_action import LOG_STD_BOUNDS
    from training.train import train

    log_std = parse_named_action("torso_dx=-3,torso_droll=-4", "trot", "--init-log-std", LOG_STD_BOUNDS)
    run = train("velocity", "ppo", 64, 1, tmp_path / "run", seed=0, progress=False, checkpoint_every=100_000,
                eval_every=100_000, n_steps=64, env="residual", gait="trot", init_log_std=log_std)
    assert json.loads((run / "run.json").read_text())["init_log_std"] == log_std
    got = PPO.load(str(run / "model.zip")).policy.log_std.detach().numpy()
    # One PPO update of 10 Adam steps at 3e-4 moves an entry by at most 3e-3; the others start at log_std_init -1.
    np.testing.assert_allclose(got[[0, 3]], [-3.0, -4.0], atol=4e-3)
    np.testing.assert_allclose(np.delete(got, [0, 3]), -1.0, atol=4e-3)


@pytest.mark.parametrize("text, message", [
    ("torso_dx=-6", "--init-log-std torso_dx=-6.0: log standard deviations lie in [-5, 1]"),
    ("stride=-2", "--init-log-std: unknown knob 'stride' of the trot action table"),
])
def test_a_bad_per_knob_initial_noise_is_refused_naming_the_entry(text, message):
    from training.named_action import LOG_STD_BOUNDS

    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_named_action(text, "trot", "--init-log-std", LOG_STD_BOUNDS)
