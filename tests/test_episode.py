"""The one episode runner (quad_env/episode.py): every tick loop ends an episode by the same rule and measures its
velocity with the same odometry."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from quad_env.envs.residual_env import AnymalResidualEnv
from quad_env.episode import Episode
from quad_env.eval.experiments.common import Settings, make_controller, make_env, make_gait
from quad_env.odometry import LOST_AFTER_QP_FAILURES
from quad_env.sim.scene import Push, ScenarioConfig

ROOT = Path(__file__).resolve().parents[1]


def _episode(scenario: ScenarioConfig | None = None, gait: str = "trot", **options):
    scenario = scenario or ScenarioConfig()
    settings = Settings(progress=False, gait=gait, command_vx_mps=0.5 if gait == "trot" else 0.1)
    controller = make_controller(settings)
    env = make_env(scenario)
    env.reset(seed=0)
    episode = Episode.through_env(env, controller, make_gait(settings, scenario), **options)
    episode.reset()
    return env, controller, episode


def _failing_qp(controller):
    compute = controller.compute
    controller.compute = lambda state, ref: compute(state, ref)._replace(qp_failed=True)


def test_an_episode_whose_qp_fails_every_tick_ends_as_a_lost_control_fall_at_exactly_the_limit():
    env, controller, episode = _episode(qp_loss_limit=LOST_AFTER_QP_FAILURES)
    _failing_qp(controller)
    end = episode.run(400)
    assert episode.ticks == LOST_AFTER_QP_FAILURES
    assert end.fell and end.lost_control and not end.diverged and end.error is None
    assert end.fall_time_s == end.end_time_s == pytest.approx(LOST_AFTER_QP_FAILURES * env.unwrapped.scenario.control_dt_s)
    env.close()


def test_without_a_qp_loss_limit_failing_qps_do_not_end_the_episode():
    env, controller, episode = _episode()
    _failing_qp(controller)
    end = episode.run(LOST_AFTER_QP_FAILURES + 10)
    assert not end.ended and episode.ticks == LOST_AFTER_QP_FAILURES + 10 and episode.qp_loss.longest == 50
    env.close()


def test_a_controller_error_ends_the_episode_as_a_fall_only_where_the_caller_counts_it_so():
    for errors_end in (True, False):
        env, controller, episode = _episode(controller_errors_end=errors_end)

        def broken(state, ref):
            raise np.linalg.LinAlgError("singular stance")

        controller.compute = broken
        if errors_end:
            end = episode.run(10)
            assert end.fell and end.error == "LinAlgError: singular stance" and episode.ticks == 0
        else:
            with pytest.raises(np.linalg.LinAlgError):
                episode.run(10)
        env.close()


def test_a_robot_pushed_over_ends_the_episode_as_a_fall_at_the_env_s_fall():
    shove = ScenarioConfig(pushes=(Push(start_s=0.6, duration_s=0.2, force_N=(0.0, 1500.0, 0.0)),))
    env, _, episode = _episode(shove, gait="walk")
    end = episode.run(4000)
    assert end.fell and not end.lost_control and not end.time_limit_reached
    assert 0.6 < end.fall_time_s < 3.0 and end.fall_time_s == pytest.approx(episode.ticks * 0.0025)
    env.close()


def test_the_episode_odometry_reads_the_trots_commanded_half_metre_per_second_in_the_heading_frame():
    env, _, episode = _episode(odometry_start=600)  # 1.5 s: a second into the gait
    end = episode.run(2400)
    vx, vy, yaw_rate = episode.mean_velocity()
    assert not end.ended
    assert vx == pytest.approx(0.5, abs=0.05) and abs(vy) < 0.05 and abs(yaw_rate) < 0.05
    env.close()


def test_the_residual_env_ends_an_episode_by_the_runners_qp_loss_rule():
    env = AnymalResidualEnv(task="velocity", gait="trot")
    env.reset(seed=0)
    _failing_qp(env.controller)
    steps = LOST_AFTER_QP_FAILURES // env.ticks_per_step
    for k in range(steps):
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        assert terminated == (k == steps - 1) and not truncated
    assert info["lost_control"] and info["fell"] and info["consecutive_qp_failures"] == LOST_AFTER_QP_FAILURES
    env.close()


def test_no_module_but_the_episode_runner_ticks_a_control_loop():
    """Every loop over control ticks goes through quad_env/episode.py (a grep of the sources' calls)."""
    offenders = []
    for path in [*ROOT.glob("quad_env/**/*.py"), *ROOT.glob("training/**/*.py"), *ROOT.glob("controllers/**/*.py")]:
        if path.name in ("episode.py", "loop.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "tick":
                target = node.func.value
                if not (isinstance(target, ast.Name) and target.id == "episode"):
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []
