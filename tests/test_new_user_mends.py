"""What a new user hit, each as a test: a bad value or a broken file is an exit 2 (or a ValueError) naming it, checked
before any work; a broken policy is an error of the sweep, never a fall; outputs appear whole; one sweep per folder."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import quad_env  # noqa: F401  (registers the envs)
from quad_env.eval.cli import build_parser
from quad_env.eval.cli import main as quad_eval
from quad_env.eval.envelope.cache import RolloutCache
from quad_env.outputs import write_json_atomic
from quad_env.sim.scene import ScenarioConfig

SHIPPED = Path(__file__).resolve().parents[1] / "docs" / "results" / "learning_residual_trot" / "seed_0"
JOINT_PD = Path(__file__).resolve().parents[1] / "docs" / "results" / "learning_joint_pd" / "seed_0"


@pytest.mark.parametrize("argv, named", [
    (["--seed", "-1"], "seed"),
    (["--jobs", "0"], "jobs"),
    (["--push-N", "-5"], "push magnitude"),
])
def test_quad_eval_refuses_a_bad_value_by_name_with_exit_2(argv, named, capsys, tmp_path):
    assert quad_eval([*argv, "--experiment", "stand", "--no-progress", "--out", str(tmp_path)]) == 2
    assert named in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing ran


def test_quad_eval_refuses_an_out_that_is_a_file_before_running_anything(capsys, tmp_path):
    out = tmp_path / "results.txt"
    out.write_text("not a folder")
    t0 = time.perf_counter()
    assert quad_eval(["--experiment", "walk", "--no-progress", "--out", str(out)]) == 2
    assert time.perf_counter() - t0 < 5.0 and "is a file" in capsys.readouterr().err


def _copy_run(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("monitor", "*.png", "policy_eval.json"))
    return dst


@pytest.mark.parametrize("name", ["model.zip", "vecnormalize.pkl"])
def test_a_truncated_policy_file_is_named_with_exit_2_before_any_episode(name, tmp_path, capsys):
    from training.cli import evaluate_main

    run = _copy_run(SHIPPED, tmp_path / "run")
    data = (run / name).read_bytes()
    (run / name).write_bytes(data[: len(data) // 3])
    assert evaluate_main(["--policy", str(run), "--task", "velocity_hard", "--episodes", "1", "--no-progress",
                          "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert name in err and "not a readable" in err
    assert not (tmp_path / "out" / "policy_eval.json").exists()


def test_a_vecnormalize_of_another_run_is_refused_naming_both_files(tmp_path):
    from quad_env.eval.policy_io import load_policy

    run = _copy_run(SHIPPED, tmp_path / "run")
    shutil.copy(JOINT_PD / "vecnormalize.pkl", run / "vecnormalize.pkl")
    with pytest.raises(ValueError, match="different runs"):
        load_policy(run)


def test_an_envelope_row_of_a_broken_policy_folder_is_an_error_not_a_fall(tmp_path, capsys):
    run = _copy_run(SHIPPED, tmp_path / "run")
    shutil.copy(JOINT_PD / "vecnormalize.pkl", run / "vecnormalize.pkl")
    out = tmp_path / "envelope"
    assert quad_eval(["--experiment", "envelope", "--policy", str(run), "--rows", "", "--limits", "payload",
                      "--envelope-seeds", "1", "--need", "1", "--bisect-steps", "1", "--rollout-s", "1",
                      "--no-progress", "--out", str(out)]) == 2
    assert "different runs" in capsys.readouterr().err
    assert not (out / "envelope.json").exists()


def test_a_cache_line_that_is_not_a_cached_rollout_is_named_with_its_line(tmp_path):
    path = tmp_path / "envelope_cache.jsonl"
    path.write_text('{"key": "a", "result": {"fell": false}}\n[1, 2]\n{"key": "b", "result": {"fell": true}}\n')
    with pytest.raises(ValueError, match=r"envelope_cache.jsonl:2 is not a cached rollout"):
        RolloutCache(path, resume=True)


def test_a_second_sweep_keeps_the_first_ones_cache_and_a_concurrent_one_is_refused(tmp_path):
    path = tmp_path / "envelope_cache.jsonl"
    first = RolloutCache(path, resume=False)
    first.add("a", {"fell": False})
    with pytest.raises(ValueError, match="another sweep is writing"):
        RolloutCache(path, resume=True)
    first.close()
    second = RolloutCache(path, resume=False)  # a fresh sweep: reruns everything, erases nothing
    second.add("b", {"fell": True})
    second.close()
    resumed = RolloutCache(path, resume=True)
    assert "a" in resumed and "b" in resumed and resumed.loaded == 2
    resumed.close()


def test_a_torn_last_cache_line_is_dropped_and_the_rest_resumes(tmp_path):
    path = tmp_path / "envelope_cache.jsonl"
    path.write_text('{"key": "a", "result": {"fell": false}}\n{"key": "b", "res')
    cache = RolloutCache(path, resume=True)
    assert cache.loaded == 1 and path.read_text() == '{"key": "a", "result": {"fell": false}}\n'
    cache.close()


def test_a_json_output_is_replaced_whole_or_left_as_it_was(tmp_path):
    path = tmp_path / "walk.json"
    write_json_atomic(path, {"fell": False})
    with pytest.raises(TypeError):
        write_json_atomic(path, {"fell": object()})  # not serialisable: the old file stays
    assert json.loads(path.read_text()) == {"fell": False}
    assert [p.name for p in tmp_path.iterdir()] == ["walk.json"]  # no temporary file left behind


@pytest.mark.parametrize("make, named", [
    (lambda: gym.make("quad_env/AnymalResidual-v0", policy_hz=0), "policy_hz"),
    (lambda: gym.make("quad_env/AnymalJointPD-v0", policy_hz=0), "policy_hz"),
    (lambda: gym.make("quad_env/AnymalResidual-v0").unwrapped.reset(options={"beyond_envelope": "yes"}),
     "beyond_envelope"),
    (lambda: gym.make("quad_env/AnymalResidual-v0", gait="trot", task="velocity").unwrapped.reset(
        options={"command": ("a", "b", "c")}), "command"),
    (lambda: ScenarioConfig(floor_mu=None), "floor_mu"),
    (lambda: ScenarioConfig(pushes=5), "pushes"),
    (lambda: ScenarioConfig(pushes=[{"start_s": 1.0, "strength": 2.0}]), "pushes"),
])
def test_a_bad_env_setting_is_a_value_error_naming_the_field(make, named):
    with pytest.raises(ValueError, match=named):
        make()


def test_quad_train_validates_the_task_before_building_a_path_from_it():
    from training.train import load_config

    with pytest.raises(ValueError, match=r"unknown task '\.\./\.\./etc/passwd'"):
        load_config("../../etc/passwd")


def test_the_policy_option_says_its_folders_are_unpickled():
    helps = {a.dest: a.help for a in build_parser()._actions}
    assert "unpickled" in helps["policy"] and "trust" in helps["policy"]
    from training.cli import evaluate_parser

    assert "trust" in {a.dest: a.help for a in evaluate_parser()._actions}["policy"]


def test_zero_action_residual_walk_still_runs_after_the_reset_checks():
    env = gym.make("quad_env/AnymalResidual-v0")
    env.reset(seed=0, options={"beyond_envelope": True, "command": 0.1})
    _, _, terminated, _, _ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert not terminated


def test_a_trot_of_the_walk_experiment_is_judged_by_the_trots_claims_and_reports_its_velocity(tmp_path):
    from quad_env.eval.report import write_report

    assert quad_eval(["--experiment", "walk", "--gait", "trot", "--command-vx", "1.0", "--duration", "6",
                      "--no-progress", "--out", str(tmp_path)]) == 0
    w = json.loads((tmp_path / "walk.json").read_text())
    assert w["gait"] == "trot" and w["fall_time_s"] is None
    assert abs(w["mean_velocity"]["vx_mps"] - 1.0) < 0.15 and w["velocity_error_mps"] < 0.15
    row = next(line for line in write_report(tmp_path).read_text().splitlines() if line.startswith("| walk"))
    assert "trot: no fall" in row and "PASS" in row and "static walk" not in row


def test_a_single_experiment_writes_to_its_own_folder_by_default():
    from quad_env.eval.cli import DEFAULT_OUT, default_out

    assert default_out("all") == DEFAULT_OUT
    assert default_out("walk") == DEFAULT_OUT / "walk" and default_out("envelope") == DEFAULT_OUT / "envelope"
    assert default_out("all", policy=True) == DEFAULT_OUT / "policy"


def test_the_eval_comparison_finds_a_moved_number_and_ignores_timings_and_added_keys(tmp_path):
    from quad_env.eval.compare import compare_folders

    old, new = tmp_path / "old", tmp_path / "new"
    write_json_atomic(old / "walk.json", {"fell": False, "distance_m": 2.964, "tick_us_median": 30.0, "runs": [1, 2]})
    write_json_atomic(new / "walk.json", {"fell": False, "distance_m": 2.964, "tick_us_median": 41.0, "runs": [1, 2],
                                          "mean_velocity": {"vx_mps": 0.1}})
    assert compare_folders(old, new) == []
    write_json_atomic(new / "walk.json", {"fell": False, "distance_m": 2.965, "runs": [1]})
    lines = compare_folders(old, new)
    assert any("distance_m" in line for line in lines) and any("runs" in line for line in lines)


def _slope_walk(scenario):
    import dataclasses

    from controllers.wbc.config import ControllerConfig
    from quad_env.eval.experiments.common import Settings
    from quad_env.eval.experiments.walk import rollout

    base = ControllerConfig()
    config = dataclasses.replace(base, qp=dataclasses.replace(base.qp, pyramid="diamond"))
    settings = Settings(progress=False, controller_mu=0.7, floor_mu=0.8)
    return rollout(settings, scenario, 8.0, "slope", config=config, reset_noise_scale=0.0)


def _feet_above_ground_m(scenario):
    import mujoco

    from quad_env.sim.simulation import FallThresholds, Simulation

    sim = Simulation(scenario, FallThresholds())
    sim.reset()
    mujoco.mj_kinematics(sim.model, sim.data)
    point, normal = (a[0] for a in sim.terrain.local_planes(np.zeros((1, 2))))
    return (sim.data.site_xpos[sim.foot_center_site_ids] - point) @ normal - sim.foot_radius


@pytest.mark.parametrize("normal", [(-0.342, 0.0, 0.940), (0.342, 0.0, 0.940), (0.0, 0.259, 0.966), (0.2, -0.2, 0.959)])
def test_a_tilted_plane_resets_the_robot_standing_on_it_with_every_foot_just_above_the_ground(normal):
    from controllers.terrain import plane

    gaps = _feet_above_ground_m(ScenarioConfig(floor_mu=0.8, terrain=plane(point=(0.0, 0.0, 0.0), normal=normal)))
    assert np.all((gaps > 0.0) & (gaps < 0.002)), gaps  # before: two feet 6 cm inside a 20° plane, two 17 cm above


def test_a_twenty_degree_plane_walks_as_the_twenty_degree_slope_does():
    import math

    from controllers.terrain import plane

    a = math.radians(20.0)
    slope_log, slope = _slope_walk(ScenarioConfig(floor_mu=0.8, slope_deg=20.0))
    plane_log, tilted = _slope_walk(ScenarioConfig(floor_mu=0.8, terrain=plane(point=(0.0, 0.0, 0.0),
                                                                                 normal=(-math.sin(a), 0.0, math.cos(a)))))
    assert not slope["fell"] and not tilted["fell"]
    assert abs(plane_log.base_pos[-1, 0] - slope_log.base_pos[-1, 0]) < 0.01
