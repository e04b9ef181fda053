"""A trained residual policy as a row of the robustness envelope: the same worlds as the P.C. rows."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import quad_env  # noqa: F401
from controllers.gaits.trot import TrotConfig, TrotGait, trot_controller_config
from controllers.wbc.config import ControllerConfig, EstimationConfig
from quad_env.eval.cli import main as quad_eval
from quad_env.eval.driver import run_controller
from quad_env.eval.envelope.rollout import POLICY_PREFIX, RolloutSpec, run_rollout
from quad_env.eval.experiments.common import (
    Settings,
    make_controller,
    make_env,
    robot,
)
from quad_env.sim.scene import Push, ScenarioConfig

SHIPPED = Path(__file__).resolve().parents[1] / "docs" / "results" / "learning_residual_trot" / "seed_0"
WORLDS = {
    "push, floor mu 0.7, told 0.45": (ScenarioConfig(floor_mu=0.7, pushes=(Push(0.8, 0.2, (0.0, 60.0, 0.0)),)),
                                      0.45, None),
    "payload 8 kg, compensation (29) at 0.6 s": (ScenarioConfig(payload_kg=8.0, payload_start_s=0.2,
                                                                payload_ramp_s=0.3), 0.5, 0.6),
}


@pytest.mark.parametrize("world", list(WORLDS))
def test_zero_action_residual_trot_reset_into_a_world_is_the_pc_trot_of_that_world_bit_for_bit(world):
    """The envelope's policy rows stand in the P.C. rows' worlds: the reset options fix scenario, command, the μ the
    controller is told and the compensation (29); at zero action the simulation is the P.C. trot's, bit for bit."""
    scenario, mu, compensation_on = WORLDS[world]
    command = (0.4, 0.1, 0.3)
    env = gym.make("quad_env/AnymalResidual-v0", gait="trot", task="velocity_hard").unwrapped
    options = {"scenario": scenario, "command": command, "controller_mu": mu, "compensation_on_s": compensation_on}
    _, info = env.reset(seed=3, options=options)
    np.testing.assert_array_equal(info["command"], command)
    for _ in range(60):  # 1.2 s: past the push / payload and the compensation's sample
        _, _, terminated, _, info = env.step(np.zeros(11, dtype=np.float32))
        assert not terminated
        np.testing.assert_array_equal(info["command"], command)  # held: no resampling
    settings = Settings(progress=False, controller_mu=mu)
    if compensation_on is None:
        controller = make_controller(settings, gait="trot")
    else:
        config = dataclasses.replace(trot_controller_config(ControllerConfig()),
                                     estimation=EstimationConfig(compensation_on_s=compensation_on))
        controller = make_controller(settings, config)
    torque_env = make_env(scenario)
    gait = TrotGait(robot(), TrotConfig(*command), terrain=scenario.ground)
    run_controller(torque_env, controller, gait, 60 * 8 / 400, 3, False)
    np.testing.assert_array_equal(env.torque_env.sim.data.qpos, torque_env.sim.data.qpos)


def test_the_residual_envs_reset_options_refuse_bad_values_naming_them():
    env = gym.make("quad_env/AnymalResidual-v0", gait="trot", task="velocity").unwrapped
    for options, message in (({"wind": 1}, "wind"), ({"command": (1.0, 0.0)}, "command"),
                             ({"controller_mu": -0.1}, "controller_mu"), ({"compensation_on_s": "soon"}, "compensation")):
        with pytest.raises(ValueError, match=message):
            env.reset(seed=0, options=options)
    walk = gym.make("quad_env/AnymalResidual-v0").unwrapped
    with pytest.raises(ValueError, match="walk"):
        walk.reset(seed=0, options={"command": (0.1, 0.1, 0.0)})


def test_a_policy_rows_rollout_reports_what_a_pc_rollout_reports():
    pytest.importorskip("stable_baselines3")
    spec = RolloutSpec(row=POLICY_PREFIX + str(SHIPPED), seed=1, duration_s=2.0)
    assert spec.policy_digest and len(spec.policy_digest) == 16
    assert RolloutSpec.from_key(spec.key) == spec
    policy, pc = run_rollout(spec), run_rollout(RolloutSpec(row="pc_trot", seed=1, duration_s=2.0))
    assert set(policy) == set(pc)
    assert not policy["fell"] and policy["qp_failures"] == 0
    assert 0.3 < policy["velocity"][0] < 0.7  # the nominal trot command, 0.5 m/s


def test_a_policy_row_needs_a_residual_run_folder_with_its_files(tmp_path):
    bare = tmp_path / "bare"
    bare.mkdir()
    with pytest.raises(ValueError, match="run.json"):
        RolloutSpec(row=POLICY_PREFIX + str(bare))
    jpd = tmp_path / "jpd"
    shutil.copytree(SHIPPED, jpd)
    run = json.loads((jpd / "run.json").read_text())
    (jpd / "run.json").write_text(json.dumps({**run, "env_id": "quad_env/AnymalJointPD-v0"}))
    with pytest.raises(ValueError, match="AnymalJointPD-v0"):
        RolloutSpec(row=POLICY_PREFIX + str(jpd))


def test_a_reduced_envelope_takes_a_policy_row_beside_the_pc_trot(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "env"
    argv = ["--experiment", "envelope", "--rows", "pc_trot", "--policy", str(SHIPPED), "--limits", "push",
            "--directions", "left", "--envelope-seeds", "1", "--need", "1", "--bisect-steps", "1", "--rollout-s", "3.5",
            "--jobs", "1", "--no-progress", "--out", str(out)]
    assert quad_eval(argv) == 0
    result = json.loads((out / "envelope.json").read_text())
    rows = {r["row"]: r for r in result["rows"]}
    policy = rows[POLICY_PREFIX + str(SHIPPED)]
    assert policy["controller"] == "residual" and policy["gait"] == "trot" and policy["policy"] == str(SHIPPED)
    assert set(policy["push_impulse_Ns"]) >= {"left"} and policy["rollouts"] >= 2
    assert set(rows["pc_trot"]) <= set(policy)
    report = (out / "report.md").read_text()
    assert "envelope, policy:" in report and "against pc_trot" in report and "of 1 limits" in report
