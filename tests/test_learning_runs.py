"""quad-train --seeds on local and Ray, the multi-run policy evaluation, the learning comparison, the shipped runs."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from training.train_cli import main as quad_train  # noqa: E402

SHIPPED = Path(__file__).resolve().parents[1] / "docs" / "results"
TINY = ["--env", "joint_pd", "--task", "velocity", "--seeds", "0,1", "--timesteps", "256", "--n-steps", "128",
        "--n-envs", "1", "--eval-every", "1000000", "--checkpoint-every", "1000000", "--no-progress"]


def _metrics(out: Path) -> list[dict]:
    return [json.loads((out / f"seed_{s}" / "run.json").read_text())["metrics"] for s in (0, 1)]


@pytest.mark.slow
def test_two_tiny_seeds_give_the_same_run_metrics_on_local_and_on_ray(tmp_path):
    assert quad_train([*TINY, "--out", str(tmp_path / "local"), "--backend", "local"]) == 0
    assert quad_train([*TINY, "--out", str(tmp_path / "ray"), "--backend", "ray"]) == 0
    local, ray = _metrics(tmp_path / "local"), _metrics(tmp_path / "ray")
    assert local == ray
    assert local[0]["policy_parameter_sum"] != local[1]["policy_parameter_sum"]  # the seeds differ
    run = json.loads((tmp_path / "ray" / "seed_0" / "run.json").read_text())
    assert run["policy_steps_per_s"] > 0 and run["env_steps_per_s"] > 0 and run["timesteps"] == 256


@pytest.mark.parametrize("argv, message", [
    (["--env", "quadruped"], "unknown env 'quadruped'"),
    (["--gait", "pronk"], "unknown gait 'pronk'"),
    (["--seeds", "0,1", "--backend", "slurm"], "unknown backend 'slurm'"),
    (["--seeds", "0,x"], "'x'"),
    (["--seeds", "0,0"], "repeats"),
    (["--ray-address", "127.0.0.1:6379"], "apply to --seeds"),
    (["--worker-spin-s", "-0.5"], "--worker-spin-s must be >= 0 [s], got -0.5"),
    (["--seeds", "0,1", "--worker-spin-s", "nan"], "--worker-spin-s must be >= 0 [s], got nan"),
    (["--seeds", "0,1", "--resume", "/nonexistent/runs"], "missing: /nonexistent/runs/seed_0, /nonexistent/runs/seed_1"),
    (["--gait", "trot", "--velocity-reward", "dense"], "unknown velocity reward 'dense'"),
    (["--velocity-reward", "precise"], "--velocity-reward applies to the velocity tasks"),
    (["--gait", "trot", "--init-action", "gait_period=1"], "unknown knob 'gait_period' of the trot action table"),
    (["--env", "joint_pd", "--task", "velocity", "--init-action", "torso_dz=1"],
     "--init-action warm-starts PPO (or the cma search) on the residual env, not ppo on 'joint_pd'"),
    (["--algo", "sac", "--init-action", "torso_dz=1"], "warm-starts PPO (or the cma search) on the residual env, not sac"),
    (["--init-action", "torso_dz=1", "--resume", "/nonexistent/run"], "--init-action starts a new run"),
    (["--algo", "sac", "--gait", "trot", "--init-log-std", "torso_dz=-3"],
     "--init-log-std sets PPO's initial noise per knob of the residual env, not sac"),
    (["--gait", "trot", "--init-log-std", "torso_dz=-3", "--resume", "/nonexistent/run"], "--init-log-std starts a new run"),
    (["--gait", "trot", "--init-log-std", "torso_dz=2"], "log standard deviations lie in [-5, 1]"),
    (["--gait", "trot", "--hold-knobs", "torso_dz=2"], "--hold-knobs torso_dz=2.0: actions lie in [-1, 1]"),
    (["--gait", "trot", "--hold-knobs", "pitch=0"], "--hold-knobs: unknown knob 'pitch' of the trot action table"),
    (["--env", "joint_pd", "--task", "velocity", "--hold-knobs", "torso_dz=0"], "--hold-knobs applies to --env residual"),
    (["--gait", "trot", "--hold-knobs", "torso_dz=0", "--init-action", "torso_dz=1"],
     "--init-action names ['torso_dz'], which --hold-knobs holds"),
    (["--task", "velocity_hard", "--hyperparams", "policy_kwargs.log_std=-2"],
     "ppo.policy_kwargs has no entry 'log_std'"),
    (["--hyperparams", "n_epochs=3", "--resume", "/nonexistent/run"], "--hyperparams apply to a new run"),
])
def test_bad_training_arguments_exit_2_naming_the_value(argv, message, capsys, tmp_path):
    assert quad_train([*argv, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


def test_the_velocity_reward_reaches_the_training_envs_and_the_default_leaves_the_run_keywords_as_they_were():
    from training.train import env_kwargs, make_env_fn

    assert env_kwargs("residual", "trot") == {"gait": "trot"}
    assert env_kwargs("joint_pd", "walk") == {}
    assert env_kwargs("residual", "trot", "precise") == {"gait": "trot", "velocity_reward": "precise"}
    env = make_env_fn("velocity", "joint_pd", env_kwargs("joint_pd", "walk", "precise"))()
    assert env.unwrapped.velocity_reward == "precise"
    env.close()


def test_an_unreachable_ray_address_fails_clearly_within_30_s(tmp_path, capsys):
    t0 = time.perf_counter()
    code = quad_train([*TINY, "--backend", "ray", "--ray-address", "10.255.255.1:6379", "--out", str(tmp_path)])
    assert code == 2 and time.perf_counter() - t0 < 30
    assert "10.255.255.1:6379" in capsys.readouterr().err


def _shipped_runs(kind: str) -> list[Path]:
    return sorted(p for p in (SHIPPED / kind).glob("seed_*") if (p / "model.zip").exists())


def _shipped_run_with(run: Path, env_kwargs: dict) -> Path:
    """A copy, at ``run``, of the first shipped residual-trot run with ``env_kwargs`` added to its run.json's."""
    shutil.copytree(_shipped_runs("learning_residual_trot")[0], run)
    meta = json.loads((run / "run.json").read_text())
    meta["env_kwargs"] = {**meta["env_kwargs"], **env_kwargs}
    (run / "run.json").write_text(json.dumps(meta))
    return run


def test_a_policy_folder_without_its_vecnormalize_file_is_refused_naming_the_file(tmp_path):
    from training.evaluate import evaluate

    run = tmp_path / "run"
    shutil.copytree(_shipped_runs("learning_residual_trot")[0], run)
    (run / "vecnormalize.pkl").unlink()
    with pytest.raises(ValueError, match="vecnormalize.pkl is missing"):
        evaluate([run], "velocity_hard", 1, tmp_path / "eval", progress=False)


def test_runs_trained_under_different_velocity_rewards_are_refused_one_shared_baseline(tmp_path):
    from training.evaluate import evaluate

    dirs = []
    for name in ("legged_gym", "precise"):
        run = tmp_path / name
        shutil.copytree(_shipped_runs("learning_residual_trot")[0], run)
        meta = json.loads((run / "run.json").read_text())
        meta["env_kwargs"] = {**meta["env_kwargs"], "velocity_reward": name}
        (run / "run.json").write_text(json.dumps(meta))
        dirs.append(run)
    with pytest.raises(ValueError, match=r"different velocity rewards.*\['legged_gym', 'precise'\]"):
        evaluate(dirs, "velocity_hard", 1, tmp_path / "eval", progress=False)


def test_runs_of_different_action_tables_are_refused_one_shared_baseline(tmp_path):
    from training.evaluate import evaluate

    dirs = []
    for table in (None, "trot_wide"):
        run = tmp_path / str(table)
        shutil.copytree(_shipped_runs("learning_residual_trot")[0], run)
        meta = json.loads((run / "run.json").read_text())
        if table is not None:
            meta["env_kwargs"] = {**meta["env_kwargs"], "action_table": table}
        (run / "run.json").write_text(json.dumps(meta))
        dirs.append(run)
    with pytest.raises(ValueError, match=r"different action tables.*\['None', 'trot_wide'\]"):
        evaluate(dirs, "velocity_hard", 1, tmp_path / "eval", progress=False)


def test_the_action_table_is_recorded_only_when_not_the_gaits_own_and_only_for_the_residual():
    from training.train import env_kwargs

    assert env_kwargs("residual", "trot", "precise", "trot") == {"gait": "trot", "velocity_reward": "precise"}
    assert env_kwargs("residual", "trot", "legged_gym", "trot_wide") == {"gait": "trot", "action_table": "trot_wide"}
    with pytest.raises(ValueError, match="--action-table applies to --env residual"):
        env_kwargs("joint_pd", "walk", "legged_gym", "trot_wide")
    with pytest.raises(ValueError, match="unknown action_table 'trot_wide' for gait 'walk'"):
        env_kwargs("residual", "walk", "legged_gym", "trot_wide")


def test_held_knobs_are_recorded_for_the_residual_only_and_a_warm_start_cannot_name_one():
    from training.named_action import named_action_vector
    from training.train import env_kwargs

    held = {"torso_dx": 0.0, "torso_dpitch": 0.0}
    assert env_kwargs("residual", "trot", "legged_gym", None, held) == {"gait": "trot", "held_knobs": held}
    assert env_kwargs("residual", "trot", "legged_gym", None, {}) == {"gait": "trot"}
    with pytest.raises(ValueError, match="--hold-knobs applies to --env residual"):
        env_kwargs("joint_pd", "walk", "legged_gym", None, held)
    v = named_action_vector({"period": -0.75, "torso_stiffness": 1.0}, "trot", held)
    assert v.shape == (9,) and v[3] == 1.0 and v[8] == -0.75  # torso_dy, _dz, _droll, stiffness, ..., period
    with pytest.raises(ValueError, match=r"--init-log-std names \['torso_dpitch'\], which --hold-knobs holds"):
        named_action_vector({"torso_dpitch": -3.0}, "trot", held, "--init-log-std")


def test_quad_train_trains_a_policy_over_the_free_knobs_starting_at_the_warm_start(tmp_path):
    from stable_baselines3 import PPO

    out = tmp_path / "run"
    assert quad_train(["--env", "residual", "--gait", "trot", "--task", "velocity", "--timesteps", "64",
                       "--n-steps", "32", "--n-envs", "1", "--hold-knobs", "torso_dx=0,torso_dy=0,torso_dz=0",
                       "--init-action", "period=-0.5", "--init-log-std", "qp_mu=-3", "--no-progress",
                       "--out", str(out)]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["env_kwargs"]["held_knobs"] == {"torso_dx": 0.0, "torso_dy": 0.0, "torso_dz": 0.0}
    policy = PPO.load(str(out / "model.zip")).policy
    assert policy.action_net.bias.shape == (8,) and policy.log_std.shape == (8,)
    assert policy.action_net.bias[-1].item() == pytest.approx(-0.5, abs=0.05)  # the period, the last free knob
    assert policy.log_std[5].item() == pytest.approx(-3.0, abs=0.05)  # qp_mu


def test_runs_with_different_held_knobs_are_refused_one_baseline_and_a_constant_cannot_move_a_held_knob(tmp_path):
    from training.evaluate import evaluate

    dirs = [_shipped_run_with(tmp_path / f"held_{len(held)}", {"held_knobs": held} if held else {})
            for held in ({}, {"torso_dx": 0.0})]
    with pytest.raises(ValueError, match=r"different held knobs.*\['None', \"\{'torso_dx': 0.0\}\"\]"):
        evaluate(dirs, "velocity_hard", 1, tmp_path / "eval", progress=False)
    with pytest.raises(ValueError, match=r"--constant-action sets \['torso_dx'\], which the runs hold at"):
        evaluate(dirs[1:], "velocity_hard", 1, tmp_path / "eval", progress=False, constant_action="torso_dx=1")


def test_a_resumed_run_refuses_env_keywords_other_than_the_ones_it_trained_with(tmp_path):
    from training.train import train

    run = tmp_path / "run"
    shutil.copytree(_shipped_runs("learning_residual_trot")[0], run)
    with pytest.raises(ValueError, match=r"trained with env keywords \{'gait': 'trot'\}.*'action_table': 'trot_wide'"):
        train("velocity_hard", "ppo", 400_000, 1, tmp_path / "out", resume=run, env="residual", gait="trot",
              progress=False, action_table="trot_wide")


def test_the_shipped_residual_trot_runs_evaluate_on_a_fresh_clone_without_training(tmp_path):
    from training.evaluate import evaluate

    runs = _shipped_runs("learning_residual_trot")
    assert len(runs) == 3
    r = evaluate(runs[:1], "velocity_hard", 1, tmp_path, progress=False)
    for key in ("success_rate", "success_rate_ci95", "mean_velocity_error_mps", "mean_return", "falls",
                "torque_saturation_ticks", "friction_cone_violation_ticks"):
        assert key in r["policy"] and key in r["baseline"] and key in r["runs"][0]
    assert r["baseline_controller"].startswith("AnymalResidual-v0(gait='trot')")
    assert (tmp_path / "policy_eval.json").exists() and (tmp_path / "policy_eval.png").exists()


def test_the_learning_comparison_reads_the_shipped_runs_and_says_when_each_method_reached_the_baseline(tmp_path):
    from training.learning import run

    runs = _shipped_runs("learning_residual_trot") + _shipped_runs("learning_joint_pd")
    result = run(runs, tmp_path, baseline_episodes=1)
    assert set(result["methods"]) == {"residual trot", "joint PD, from scratch"}
    for m in result["methods"].values():
        assert len(m["runs"]) == 3 and len(m["success_rate_mean"]) == len(result["grid_steps"])
        assert "steps_to_baseline_success" in m and "wall_s_to_baseline_success" in m
    assert (tmp_path / "learning.png").exists()


def test_quad_eval_learning_plays_as_many_baseline_episodes_as_episodes_asks(tmp_path):
    from quad_env.eval.cli import main as quad_eval

    runs = [str(p) for p in _shipped_runs("learning_residual_trot")[:1]]
    assert quad_eval(["--experiment", "learning", "--runs", *runs, "--episodes", "2", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "learning.json").read_text())
    assert result["baseline"]["episodes"] == 2


def test_the_learning_comparison_keeps_runs_of_another_velocity_reward_apart_from_the_default_ones():
    from training.learning import method_of

    trot = {"env_id": "quad_env/AnymalResidual-v0", "env_kwargs": {"gait": "trot"}}
    pd = {"env_id": "quad_env/AnymalJointPD-v0", "env_kwargs": {}}
    assert method_of(trot) == "residual trot" and method_of(pd) == "joint PD, from scratch"
    precise = {**trot, "env_kwargs": {"gait": "trot", "velocity_reward": "precise"}}
    assert method_of(precise) == "residual trot, precise reward"
    assert method_of({**pd, "env_kwargs": {"velocity_reward": "precise"}}) == "joint PD, from scratch, precise reward"
    warm = {**precise, "init_action": {"period": -1.0}}
    assert method_of(warm) == "residual trot, precise reward, warm start"
    quiet = {**warm, "hyperparams": {"policy_kwargs.log_std_init": -2}}
    assert method_of(quiet) == "residual trot, precise reward, warm start, policy_kwargs.log_std_init=-2"
    wide = {**warm, "env_kwargs": {**precise["env_kwargs"], "action_table": "trot_wide"}}
    assert method_of(wide) == "residual trot, precise reward, warm start, trot_wide table"
    assert method_of({**wide, "init_log_std": {"torso_dx": -3.0}}).endswith("trot_wide table, per-knob noise")
    held = {**wide, "env_kwargs": {**wide["env_kwargs"], "held_knobs": {"torso_dx": 0.0, "torso_dy": 0.0}}}
    assert method_of(held).endswith("trot_wide table, 2 knobs held")
    estimated = {**held, "env_kwargs": {**held["env_kwargs"], "friction_estimate": True}}
    assert method_of(estimated).endswith("2 knobs held, friction estimate")


def test_a_constant_action_of_zero_plays_exactly_the_baseline_and_another_one_does_not(tmp_path):
    from training.evaluate import evaluate

    runs = _shipped_runs("learning_residual_trot")[:1]
    zero = evaluate(runs, "velocity_hard", 1, tmp_path / "zero", progress=False, constant_action={"period": 0.0})
    assert zero["constant_action"]["action"] == {"period": 0.0}
    for key in ("mean_velocity_error_mps", "mean_return", "friction_cone_violation_ticks", "torque_saturation_ticks"):
        assert zero["constant_action"][key] == zero["baseline"][key]  # zero action: the analytic trot, bit for bit
    assert zero["paired_constant_vs_baseline"]["velocity_error_difference_mps"] == 0.0
    assert zero["paired_runs_vs_constant"] == zero["paired"]
    short = evaluate(runs, "velocity_hard", 1, tmp_path / "short", progress=False, constant_action={"period": -1.0})
    assert short["constant_action"]["mean_velocity_error_mps"] != short["baseline"]["mean_velocity_error_mps"]
    assert short["baseline"] == zero["baseline"] and short["runs"] == zero["runs"]
    assert (tmp_path / "short" / "policy_eval.png").exists()


def test_the_shipped_run_with_held_knobs_on_the_ramp_table_evaluates_and_its_constant_carries_the_held_values(tmp_path):
    from training.evaluate import evaluate, load_run

    runs = _shipped_runs("learning_residual_trot_friction")
    assert len(runs) == 3
    run = load_run(runs[0])
    held = run["env_kwargs"]["held_knobs"]
    assert run["env_kwargs"]["action_table"] == "trot_wide_accel"  # 12 knobs, 5 of them the policy's
    assert set(held) == {"torso_dx", "torso_dy", "torso_dz", "torso_droll", "torso_dpitch", "qp_mu", "command_accel"}
    assert run["init_action"] == {"torso_stiffness": 1.0, "swing_apex": -1.0, "period": -0.75}
    r = evaluate(runs[:1], "velocity_hard", 1, tmp_path, progress=False, constant_action="period=-0.75")
    assert r["constant_action"]["action"] == {**held, "period": -0.75}
    assert r["runs"][0]["episodes"] == 1 and r["baseline"]["episodes"] == 1
    assert len(r["baseline"]["falls_by_floor_mu"]) == 3


def test_validation_seeds_are_other_episodes_than_the_held_out_ones_and_record_their_floor_friction(tmp_path):
    from training.evaluate import HELD_OUT_SEED, VALIDATION_SEED, evaluate

    runs = _shipped_runs("learning_residual_trot")[:1]
    held_out = evaluate(runs, "velocity_hard", 1, tmp_path / "held", progress=False)
    val = evaluate(runs, "velocity_hard", 1, tmp_path / "val", progress=False, first_seed=VALIDATION_SEED)
    assert held_out["episode_seeds"] == [HELD_OUT_SEED] and val["episode_seeds"] == [VALIDATION_SEED]
    mu_held, mu_val = held_out["baseline"]["per_episode"]["floor_mu"], val["baseline"]["per_episode"]["floor_mu"]
    assert mu_held != mu_val  # another world
    assert all(0.25 <= m <= 0.8 for m in mu_held + mu_val)  # velocity_hard's floor friction range
    assert held_out["runs"][0]["per_episode"]["floor_mu"] == mu_held  # the run plays the baseline's worlds
    bins = val["baseline"]["falls_by_floor_mu"]
    assert [b["floor_mu_max"] for b in bins] == [0.35, 0.5, None]
    assert sum(b["episodes"] for b in bins) == 1 and sum(b["falls"] for b in bins) == val["baseline"]["falls"]


def test_falls_by_floor_friction_count_each_episode_in_its_bin():
    from training.evaluate import falls_by_floor_mu

    eps = [{"floor_mu": mu, "fell": fell, "velocity_error_mps": err}
           for mu, fell, err in ((0.26, True, 0.2), (0.34, False, 0.1), (0.35, False, 0.05), (0.79, True, 0.3))]
    bins = falls_by_floor_mu(eps)
    assert [(b["episodes"], b["falls"]) for b in bins] == [(2, 1), (1, 0), (1, 1)]
    assert bins[0]["mean_velocity_error_mps"] == pytest.approx(0.15) and bins[1]["floor_mu_min"] == 0.35
    assert falls_by_floor_mu(eps, (0.2,))[0] == {"floor_mu_min": 0.0, "floor_mu_max": 0.2, "episodes": 0, "falls": 0,
                                                 "mean_velocity_error_mps": None}


@pytest.mark.parametrize("argv, message", [
    (["--constant-action", "period=-1"], "--constant-action applies to --policy"),
    (["--first-seed", "30000"], "--first-seed applies to --policy"),
    (["--policy", str(SHIPPED / "learning_residual_trot" / "seed_0"), "--first-seed", "-1"],
     "--first-seed must be an integer >= 0, got -1"),
    (["--policy", str(SHIPPED / "learning_residual_trot" / "seed_0"), "--constant-action", "stride=1"],
     "--constant-action: unknown knob 'stride' of the trot action table"),
    (["--policy", str(SHIPPED / "learning_residual_trot" / "seed_0"), "--constant-action", "command_accel=1"],
     "--constant-action: unknown knob 'command_accel' of the trot action table"),
])
def test_a_bad_constant_action_exits_2_naming_it(argv, message, capfd, tmp_path):
    from quad_env.eval.cli import main as quad_eval_main

    assert quad_eval_main([*argv, "--out", str(tmp_path)]) == 2
    assert message in capfd.readouterr().err


def test_runs_with_and_without_the_friction_estimate_are_refused_one_baseline_and_their_constant_keeps_it(tmp_path):
    from training.evaluate import evaluate

    dirs = [_shipped_run_with(tmp_path / f"fe_{fe}", {"friction_estimate": True} if fe else {}) for fe in (False, True)]
    with pytest.raises(ValueError, match=r"different friction estimates.*\['False', 'True'\]"):
        evaluate(dirs, "velocity_hard", 1, tmp_path / "eval", progress=False)
    result = evaluate(dirs[1:], "velocity_hard", 1, tmp_path / "eval", progress=False, constant_action="qp_mu=0")
    assert result["constant_action"]["friction_estimate"] is True  # the runs' prior: their env at the constant
    assert result["runs"][0]["env_kwargs"]["friction_estimate"] is True


def test_the_shipped_run_over_the_friction_estimate_evaluates_with_the_estimate_and_its_baseline_without(tmp_path):
    from training.evaluate import evaluate, load_run

    runs = _shipped_runs("learning_residual_trot_friction")
    assert len(runs) == 3
    kwargs = load_run(runs[0])["env_kwargs"]
    assert kwargs["friction_estimate"] is True and kwargs["held_knobs"]["qp_mu"] == 0.0  # told 0.5, capped by μ̂
    r = evaluate(runs[:1], "velocity_hard", 1, tmp_path, progress=False,
                 constant_action="period=-0.75,swing_apex=-1,torso_stiffness=1")
    assert r["runs"][0]["episodes"] == 1 and r["constant_action"]["friction_estimate"] is True
    # The baseline is the analytic trot without the estimate: the same first episode as the residual trot's baseline
    # (both evaluated now: the shipped JSON is the trot of its date, the trot has changed since).
    plain = evaluate(_shipped_runs("learning_residual_trot")[:1], "velocity_hard", 1, tmp_path / "plain",
                     progress=False)
    assert plain["runs"][0]["env_kwargs"].get("friction_estimate", False) is False
    assert r["baseline"]["per_episode"]["velocity_error_mps"][0] == \
        plain["baseline"]["per_episode"]["velocity_error_mps"][0]
