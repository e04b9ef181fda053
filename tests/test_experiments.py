"""The controller in closed loop with MuJoCo: standing, pushes, static walking (issue acceptance)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from quad_env.eval.cli import main as quad_eval
from quad_env.eval.driver import run_controller
from quad_env.eval.experiments import push, stand, walk
from quad_env.eval.experiments.common import Settings, make_controller, make_env, make_gait
from quad_env.sim.scene import ScenarioConfig

G = 9.81


def test_predicted_contact_forces_match_mujoco_while_standing():
    scenario = ScenarioConfig()
    env = make_env(scenario)
    settings = Settings(progress=False)
    log = run_controller(env, make_controller(settings), make_gait(Settings(), scenario, "stand"), 2.0, 0, False)
    weight = env.sim.robot_mass_kg * G
    settled = log.t > 1.0
    err = np.abs(log.contact_predicted[settled] - log.contact_measured[settled]).max()
    assert err < 0.05 * weight
    assert log.contact_measured[-1, :, 2].sum() == pytest.approx(weight, rel=0.01)
    assert log.contact_predicted[-1, :, 2].sum() == pytest.approx(weight, rel=0.01)


def test_standing_holds_the_height_without_qp_failures(tmp_path):
    result = stand.run(Settings(duration_s=4.0, progress=False), tmp_path)
    assert not result["fell"]
    assert result["height_rmse_m"] < 0.005
    assert result["qp_failures"] == 0
    assert (tmp_path / "stand.json").exists() and (tmp_path / "stand.png").exists()


@pytest.mark.parametrize(("force", "direction"), [(30.0, "down"), (60.0, "down"), (40.0, "left")])
def test_push_is_estimated_within_10_percent_as_stiffness_times_error(tmp_path, force, direction):
    result = push.run(Settings(push_N=force, push_dir=direction, progress=False), tmp_path)
    pc, hqp = result["pc"], result["hqp"]
    assert not pc["fell"] and not hqp["fell"]
    assert pc["estimated_force_N"] == pytest.approx(force, rel=0.10)
    # The HQP's gain times its error is an acceleration: far from the force (the paper's Figure 4), until
    # the torso's motion-space inertia Λc(q) (15) converts it.
    assert abs(hqp["estimated_force_N"]) < 0.2 * force
    assert hqp["converted_force_N"] == pytest.approx(force, rel=0.10)
    assert 20.0 < hqp["torso_inertia_along_push_kg"] < 30.5, "less than the robot's 30.5 kg: the feet stand still"
    if direction == "down":
        # Similar effective vertical stiffness of the two controllers.
        assert hqp["height_drop_m"] == pytest.approx(pc["height_drop_m"], rel=0.30)


def test_short_static_walk_progresses_without_slipping(tmp_path):
    result = walk.run(Settings(duration_s=8.0, progress=False), tmp_path)
    assert not result["fell"]
    assert result["distance_m"] >= 0.8 * result["commanded_distance_m"]
    assert result["tracking_rmse_m"]["z"] < 0.02
    assert result["max_stance_slip_speed_mps"] < 0.05
    assert result["qp_failures"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("floor_mu", [1.0, 0.5])
def test_thirty_second_static_walk_meets_the_acceptance(tmp_path, floor_mu):
    result = walk.run(Settings(duration_s=30.0, floor_mu=floor_mu, command_vx_mps=0.1, progress=False), tmp_path)
    assert not result["fell"]
    assert result["distance_m"] >= 0.8 * 0.1 * 29.5
    assert result["tracking_rmse_m"]["z"] < 0.02
    assert result["max_stance_slip_speed_mps"] < 0.05
    assert result["qp_failures"] == 0


@pytest.mark.slow
def test_ten_second_stand_meets_the_acceptance(tmp_path):
    assert quad_eval(["--experiment", "stand", "--duration", "10", "--out", str(tmp_path), "--no-progress"]) == 0
    result = json.loads((tmp_path / "stand.json").read_text())
    assert not result["fell"] and result["height_rmse_m"] < 0.005 and result["qp_failures"] == 0


@pytest.mark.parametrize("seed", range(6))
def test_the_gait_never_calls_an_airborne_foot_a_stance_foot(seed):
    """At every planned touchdown the foot already touches the floor, whatever the reset's joint noise
    (it moved the feet's initial heights by −1.7 … +2.0 mm, and with them a footprint-anchored ground:
    seeds 1 and 4 landed 2.5–10 ms after the gait said stance). And not long before: the swing's last
    millimetres take tens of milliseconds."""
    settings = Settings(progress=False)
    scenario = ScenarioConfig(floor_mu=0.22)
    gait = make_gait(settings, scenario)
    log = run_controller(make_env(scenario), make_controller(settings), gait, 4.0, seed, False)
    stance = log.stance.astype(bool)
    fn = log.contact_measured[..., 2]
    touchdowns = np.argwhere(stance[1:] & ~stance[:-1]) + [1, 0]
    assert len(touchdowns) == 4
    for k, leg in touchdowns:
        assert fn[k, leg] > 0.0, f"foot {leg} still in the air at its touchdown, t = {log.t[k]:.4f} s"
        first = np.flatnonzero(fn[k - 40:k + 1, leg] > 0.0)[0]  # contact within the last 0.1 s of the swing
        assert (40 - first) * scenario.control_dt_s < 0.05, "the foot landed more than 50 ms early"


def test_predicted_contact_forces_match_mujoco_while_walking():
    """(35) in closed loop over a 6 s static walk: the QP's force on each held stance foot against
    MuJoCo's [N] (median 0.36 N, p95 3.6 N measured; the touch-down impacts make the tail). It is
    not a payload check: with 2 kg unknown to the controller the median is 0.53 N, as the legs'
    torques still give the forces (measured)."""
    from quad_env.metrics import _held_stance

    scenario = ScenarioConfig()
    log, _ = walk.rollout(Settings(progress=False), scenario, 6.0, "walk")
    held = _held_stance(log.stance) & (log.t > 1.0)[:, None]
    err = np.linalg.norm(log.contact_measured - log.contact_predicted, axis=-1)[held]
    weight = 30.475 * G
    assert np.median(err) < 1.0 and np.percentile(err, 95) < 0.02 * weight


def test_quad_eval_rejects_a_bad_push_direction(capsys):
    with pytest.raises(SystemExit):
        quad_eval(["--experiment", "push", "--push-dir", "sideways"])
    assert "invalid choice" in capsys.readouterr().err


@pytest.mark.parametrize(("args", "message"), [
    (["--experiment", "push", "--duration", "1"], "push experiment needs --duration ≥ 5 s"),
    (["--experiment", "payload", "--duration", "20"], "payload experiment needs --duration ≥ 27 s"),
    (["--experiment", "payload", "--controller", "hqp"], "needs the proposed controller"),
    (["--experiment", "slope", "--controller", "hqp"], "slope experiment needs the proposed controller"),
    (["--experiment", "walk", "--controller", "hqp", "--regulariser", "paper"], "the HQP baseline's last level has"),
])
def test_quad_eval_refuses_an_experiment_it_cannot_measure_and_says_why(tmp_path, capsys, args, message):
    assert quad_eval([*args, "--out", str(tmp_path), "--no-progress"]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "report.md").exists()


def test_rollouts_in_two_processes_give_the_same_results_as_in_one(tmp_path):
    from quad_env.eval.experiments import friction_sweep

    one = friction_sweep.run(Settings(duration_s=0.5, progress=False), tmp_path / "one")
    two = friction_sweep.run(Settings(duration_s=0.5, progress=False, jobs=2), tmp_path / "two")
    assert one == two
    with pytest.raises(ValueError, match="jobs must be an integer >= 1, got 0"):
        Settings(jobs=0)


def test_the_ice_experiment_runs_the_hqp_baseline_at_every_controller_mu(tmp_path):
    assert quad_eval(["--experiment", "ice", "--controller", "hqp", "--duration", "0.6", "--out", str(tmp_path),
                      "--no-progress"]) == 0
    result = json.loads((tmp_path / "ice.json").read_text())
    assert result["controller"] == "hqp" and set(result["thresholds"]) == {"runs"}
    assert [x["regulariser"] for x in result["runs"]] == ["hqp"] * 6
    assert "| ice (Fig. 7), HQP baseline |" in (tmp_path / "report.md").read_text()


def test_the_papers_regulariser_is_minimum_torque_alone_and_every_json_and_report_row_says_so(tmp_path):
    paper = make_controller(Settings(regulariser="paper"))
    default = make_controller(Settings())
    assert paper.config.qp.tangential_weight == 0.0 < default.config.qp.tangential_weight
    assert dataclasses.replace(paper.config.qp, tangential_weight=default.config.qp.tangential_weight) == \
        default.config.qp, "nothing else changes"
    assert quad_eval(["--experiment", "stand", "--regulariser", "paper", "--duration", "1", "--out", str(tmp_path),
                      "--no-progress"]) == 0
    assert json.loads((tmp_path / "stand.json").read_text())["regulariser"] == "paper"
    assert "| stand, paper's regulariser |" in (tmp_path / "report.md").read_text()
    with pytest.raises(ValueError, match="regulariser must be one of"):
        Settings(regulariser="minimum-torque")


def test_the_ice_experiment_runs_its_own_regularisers_whatever_the_setting(monkeypatch, tmp_path):
    from quad_env.eval.experiments import ice

    seen = []

    def capture(jobs, workers=1, desc=""):
        seen.extend(jobs)
        raise RuntimeError("captured")

    monkeypatch.setattr(ice, "run_jobs", capture)
    with pytest.raises(RuntimeError, match="captured"):
        ice.run(Settings(regulariser="paper", duration_s=0.5, progress=False), tmp_path)
    assert {job.settings.regulariser for job in seen} == {"default"}
    weights = [make_controller(job.settings, job.config).config.qp.tangential_weight for job in seen]
    k = len(ice.CONTROLLER_MUS)
    assert all(w > 0 for w in weights[:k]) and all(w == 0 for w in weights[k:]) and len(weights) == 3 * k


@pytest.mark.slow
def test_quad_eval_all_with_the_hqp_skips_only_the_payload_and_the_slope(tmp_path, capsys):
    assert quad_eval(["--experiment", "all", "--controller", "hqp", "--duration", "5", "--out", str(tmp_path),
                      "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "payload skipped" in printed and "slope skipped" in printed
    written = {p.stem for p in tmp_path.glob("*.json")}
    assert written == {"stand", "push", "walk", "ice", "friction_sweep", "timing"}


@pytest.mark.parametrize("experiment,controller", [("stand", "pc"), ("walk", "hqp")])
def test_same_seed_gives_the_same_json_bit_for_bit(tmp_path, experiment, controller):
    """Two runs of the command in separate processes write identical JSON (timings aside).

    This holds because the controllers load proxsuite's SSE2 build (``controllers.wbc.solver_backend``):
    its AVX builds gave a different last bit from run to run, depending on heap alignment.
    """
    texts = []
    for out in (tmp_path / "a", tmp_path / "b"):
        cmd = [sys.executable, "-m", "quad_env.eval.cli", "--experiment", experiment, "--controller", controller,
               "--duration", "1", "--seed", "3", "--out", str(out), "--no-progress"]
        subprocess.run(cmd, check=True, capture_output=True)
        result = json.loads((out / f"{experiment}.json").read_text())
        result.pop("tick_us_median")
        texts.append(json.dumps(result, sort_keys=True))
    assert texts[0] == texts[1]


def test_video_flag_writes_an_mp4(tmp_path):
    import os

    if os.environ.get("MUJOCO_GL", "egl") not in ("egl", "osmesa"):
        pytest.skip("offscreen rendering needs MUJOCO_GL=egl or osmesa")
    try:
        stand.run(Settings(duration_s=0.5, progress=False, video=True), tmp_path)
    except Exception as exc:  # pragma: no cover - depends on the machine's GL stack
        if "OpenGL" in str(exc) or "EGL" in str(exc) or "gl" in type(exc).__name__.lower():
            pytest.skip(f"offscreen OpenGL unavailable: {exc}")
        raise
    video = tmp_path / "stand.mp4"
    assert video.exists() and video.stat().st_size > 1000


def test_the_env_time_limit_ends_a_run_without_calling_it_a_fall():
    """gym.make's TimeLimit truncates a longer run; the driver reports that, not a fall."""
    import gymnasium as gym

    import quad_env  # noqa: F401

    env = gym.make("quad_env/AnymalTorque-v0", max_episode_steps=200)  # 0.5 s
    scenario = env.unwrapped.scenario
    log = run_controller(env, make_controller(Settings(progress=False)), make_gait(Settings(), scenario, "stand"), 1.0, 0,
                         False)
    assert not log.fell and log.fall_time_s is None and not log.diverged
    assert log.time_limit_reached and log.end_time_s == pytest.approx(0.5)
    assert len(log.t) == 200
    env.close()


def test_the_torque_env_exposes_mujocos_model_and_data_like_gymnasiums_mujoco_envs():
    import gymnasium as gym
    import mujoco

    import quad_env  # noqa: F401

    for env_id in ("quad_env/AnymalTorque-v0", "quad_env/AnymalResidual-v0"):
        env = gym.make(env_id)
        env.reset(seed=0)
        assert isinstance(env.unwrapped.model, mujoco.MjModel) and isinstance(env.unwrapped.data, mujoco.MjData)
        assert env.unwrapped.data.qpos.shape == (env.unwrapped.model.nq,) == (19,)
        env.close()


def test_the_pushes_at_speed_come_from_8_directions_on_5_seeds_at_a_seeded_phase_within_one_cycle():
    from quad_env.eval.envelope.rollout import DIRECTIONS_DEG
    from quad_env.eval.experiments.common import Settings
    from quad_env.eval.experiments.trot import PUSH_AT_SPEED_START_S, push_at_speed_jobs, push_at_speed_start_s, push_axis

    jobs = push_at_speed_jobs(Settings(seed=3, progress=False))
    assert len(jobs) == 2 * 8 * 5
    assert {(j.command[0], j.push[0]) for j in jobs} == {(1.0, 20.0), (0.5, 30.0)}
    assert {j.settings.seed for j in jobs} == set(range(3, 8)) and {j.push[1] for j in jobs} == set(DIRECTIONS_DEG)
    assert all(j.push[2] == 0.15 and j.settings.controller == "pc" for j in jobs)
    for j in jobs:  # the same phase for every direction and speed of a seed, within one 0.6 s cycle
        assert j.push_start_s == push_at_speed_start_s(j.settings.seed)
        assert PUSH_AT_SPEED_START_S <= j.push_start_s < PUSH_AT_SPEED_START_S + 0.6
    assert len({push_at_speed_start_s(s) for s in range(5)}) == 5
    np.testing.assert_allclose(push_axis("back_right"), [-np.sqrt(0.5), -np.sqrt(0.5), 0.0], atol=1e-12)
    np.testing.assert_allclose(push_axis("lateral"), [0.0, 1.0, 0.0])


@pytest.mark.parametrize("one_fell", [False, True])
def test_the_pushes_at_speed_row_passes_only_when_no_push_fell(one_fell):
    from quad_env.eval.experiments.common import Settings
    from quad_env.eval.experiments.trot import push_at_speed_jobs, pushes_at_speed
    from quad_env.eval.report import _pushes_at_speed_row

    jobs = push_at_speed_jobs(Settings(seed=0, progress=False))
    fell = [one_fell and job.command[0] == 1.0 and job.push[1] == "backward" and job.settings.seed == 4 for job in jobs]
    result = pushes_at_speed(jobs, [{"fell": f, "fall_time_s": 4.0 if f else None, "qp_failures": 0} for f in fell])
    assert result["falls"] == {"1_mps_20Ns": int(one_fell), "0.5_mps_30Ns": 0}
    assert result["seeds"] == [0, 1, 2, 3, 4]
    row = _pushes_at_speed_row(result)
    assert ("| PASS |" in row) != one_fell and ("| FAIL |" in row) == one_fell
    assert f"backward {int(one_fell)}/5" in row and "forward_right 0/5" in row


def test_the_trot_experiment_writes_every_key_the_trot_issue_names(tmp_path):
    assert quad_eval(["--experiment", "trot", "--duration", "3", "--out", str(tmp_path), "--no-progress"]) == 2
    assert quad_eval(["--experiment", "trot", "--duration", "6", "--out", str(tmp_path), "--no-progress",
                      "--jobs", "2"]) == 0
    result = json.loads((tmp_path / "trot.json").read_text())
    names = {r["name"] for r in result["runs"]}
    assert {"forward_1.0", "backward_0.5", "lateral_0.4", "turn_1.0", "combined", "forward_0.6_floor_mu_0.5",
            "hqp_forward_0.5"} <= names
    for r in result["runs"]:
        for key in ("name", "controller", "floor_mu", "command", "duration_s", "fell", "fall_time_s", "mean_velocity",
                    "velocity_error_rmse", "distance_m", "max_stance_slip_speed_mps", "qp_failures", "tick_us_median"):
            assert key in r, (r["name"], key)
        assert set(r["command"]) == set(r["mean_velocity"]) == {"vx_mps", "vy_mps", "yaw_rate_radps"}
        assert set(r["velocity_error_rmse"]) == {"xy_mps", "yaw_radps"}
    assert {r["controller"] for r in result["runs"]} == {"pc", "hqp"}
    for p in result["pushes"]:
        assert set(p) >= {"impulse_Ns", "direction", "duration_s", "fell", "max_base_speed_mps", "estimated_force_N"}
    assert (tmp_path / "trot.png").exists() and "trot, turn in place" in (tmp_path / "report.md").read_text()
