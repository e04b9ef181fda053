"""A gait is its own file(s) plus one registry entry: a throwaway gait registered here, in the test alone, runs through
the torque env, quad-eval, the residual env and the envelope with no other module edited; the controller registry
builds what the experiments built before."""

from __future__ import annotations

import dataclasses
import json

import gymnasium as gym
import numpy as np
import pytest

import quad_env  # noqa: F401  (registers the envs)
from controllers.factory import controller_config, make_controller, make_gait
from controllers.gaits.registry import GAITS, GaitEntry, gait_entry, register_gait, unregister_gait
from controllers.gaits.static_walk import WALK_ENVELOPE, StaticWalkGait, WalkConfig
from controllers.gaits.trot import trot_controller_config
from controllers.wbc.config import ControllerConfig
from controllers.wbc.hqp import HQPConfig
from controllers.wbc.registry import CONTROLLERS, controller_entry
from quad_env.eval.cli import main as quad_eval
from quad_env.eval.driver import run_controller
from quad_env.eval.envelope.rollout import RolloutSpec, run_rollout
from quad_env.eval.experiments.common import Settings, make_env, robot
from quad_env.sim.scene import ScenarioConfig

LOW_APEX_M = 0.05


def _low_crawl(model, config, terrain):
    """The static walk with a low swing apex: a gait that is not any registered one."""
    return StaticWalkGait(model, dataclasses.replace(config, apex_m=LOW_APEX_M), terrain=terrain)


@pytest.fixture
def low_crawl():
    entry = register_gait(GaitEntry("low_crawl", WalkConfig, _low_crawl, envelope=WALK_ENVELOPE,
                                    nominal_command=(0.05, 0.0, 0.0), cycle_s=3.2, command_axes=1,
                                    action_table="walk", label="Low crawl"))
    yield entry
    unregister_gait(entry.name)


def test_a_registered_gait_walks_the_torque_env_through_the_factory(low_crawl):
    settings = Settings(progress=False, gait="low_crawl", command_vx_mps=0.05)
    scenario = ScenarioConfig()
    gait = make_gait(robot(), "low_crawl", (0.05, 0.0, 0.0), scenario.ground)
    assert isinstance(gait, StaticWalkGait) and gait.apex_m == LOW_APEX_M
    log = run_controller(make_env(scenario), make_controller(robot(), settings.controller, "low_crawl"), gait, 4.0, 0,
                         False)
    assert not log.fell and log.base_pos[-1, 0] - log.base_pos[0, 0] > 0.03  # it walks forward


def test_a_registered_gait_is_a_choice_of_quad_eval_and_runs_its_walk_experiment(low_crawl, tmp_path):
    assert quad_eval(["--experiment", "walk", "--gait", "low_crawl", "--command-vx", "0.05", "--duration", "3",
                      "--no-progress", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "walk.json").read_text())
    assert result["fell"] is False


def test_a_registered_gait_runs_under_the_residual_env_at_zero_action(low_crawl):
    env = gym.make("quad_env/AnymalResidual-v0", gait="low_crawl")
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    for _ in range(25):
        obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        assert not terminated and np.isfinite(reward)
    assert env.unwrapped._gait.apex_m == LOW_APEX_M
    env.close()


def test_a_registered_gait_is_an_envelope_row_of_every_controller(low_crawl):
    for controller in CONTROLLERS:
        result = run_rollout(RolloutSpec(f"{controller}_low_crawl", duration_s=2.0))
        assert not result["fell"], (controller, result)


def test_an_unknown_gait_or_controller_is_refused_naming_the_registered_ones():
    with pytest.raises(ValueError, match=r"unknown gait 'gallop'.*'walk'.*'trot'"):
        gait_entry("gallop")
    with pytest.raises(ValueError, match=r"unknown controller 'mpc'.*'pc'.*'hqp'"):
        controller_entry("mpc")
    with pytest.raises(ValueError, match="registered already"):
        register_gait(GAITS["walk"])


def test_the_factory_builds_the_configurations_the_experiments_used():
    """The P.C. walks with its defaults (the paper's) and trots with the raised vertical gains; the HQP trots with its
    swing level above the torso's; the paper's regulariser zeroes the tangential weight."""
    model = robot()
    assert controller_config(model, "pc", "walk") == ControllerConfig()
    assert controller_config(model, "pc", "trot") == trot_controller_config(ControllerConfig())
    assert controller_config(model, "hqp", "trot") == dataclasses.replace(HQPConfig(), swing_above_torso=True)
    assert make_controller(model, "pc", "walk", mu=0.3).config.qp.mu == 0.3
    assert make_controller(model, "pc", regulariser="paper").config.qp.tangential_weight == 0.0
    with pytest.raises(ValueError, match="regulariser is the proposed controller's"):
        make_controller(model, "hqp", regulariser="paper")
    with pytest.raises(ValueError, match="needs a HQPConfig"):
        make_controller(model, "hqp", config=ControllerConfig())
