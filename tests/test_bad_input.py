"""Bad input raises a ValueError that names the bad value and what is expected."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quad_env  # noqa: F401
from quad_env.sim.scene import Push, ScenarioConfig, make_scenario

ENV_ID = "quad_env/AnymalTorque-v0"


@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV_ID)
    e.reset(seed=0)
    return e


def test_wrong_action_shape_names_both_shapes(env):
    with pytest.raises(ValueError, match=r"action must have shape \(12,\), got shape \(11,\)"):
        env.step(np.zeros(11))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_or_inf_action_is_rejected_with_its_index(env, bad):
    a = np.zeros(12)
    a[4] = bad
    with pytest.raises(ValueError, match=r"action contains NaN or inf at indices \[4\]"):
        env.step(a)


def test_non_numeric_action_is_rejected(env):
    with pytest.raises(ValueError, match="action must be numeric"):
        env.step(["a"] * 12)


def test_unknown_scenario_field_lists_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown scenario field\(s\) \['floor_friction'\]; expected some of .*floor_mu"):
        make_scenario(floor_friction=0.5)
    with pytest.raises(ValueError, match="unknown scenario field"):
        gym.make(ENV_ID, scenario={"gravity": 3.0})


def test_negative_payload_mass_is_rejected():
    with pytest.raises(ValueError, match=r"payload_kg must be >= 0 kg, got -1.0"):
        ScenarioConfig(payload_kg=-1.0)


@pytest.mark.parametrize("mu", [0.0, -0.3])
def test_non_positive_friction_is_rejected(mu):
    with pytest.raises(ValueError, match=rf"floor_mu must be > 0, got {mu}"):
        ScenarioConfig(floor_mu=mu)


def test_nan_friction_is_rejected():
    with pytest.raises(ValueError, match="floor_mu must be finite, got nan"):
        ScenarioConfig(floor_mu=float("nan"))


def test_slope_out_of_range_is_rejected():
    with pytest.raises(ValueError, match=r"slope_deg must be in \[0, 45\] deg, got 60.0"):
        ScenarioConfig(slope_deg=60.0)


def test_control_rate_must_divide_the_physics_rate():
    with pytest.raises(ValueError, match="must be a positive integer"):
        ScenarioConfig(control_hz=300.0)


def test_bad_push_is_rejected():
    with pytest.raises(ValueError, match=r"push duration_s must be > 0 s, got 0.0"):
        Push(start_s=1.0, duration_s=0.0, force_N=(0, 0, -30))
    with pytest.raises(ValueError, match="push force_N must be 3 finite numbers"):
        Push(start_s=1.0, duration_s=1.0, force_N=(0, 0))


def test_unknown_reset_option_is_rejected(env):
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['foo'\]"):
        env.reset(options={"foo": 1})


def test_bad_render_mode_is_rejected():
    from quad_env.envs.torque_env import AnymalTorqueEnv

    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        AnymalTorqueEnv(render_mode="ascii")


@pytest.mark.parametrize("bad", [(0.0, 0.0), (0.0, np.nan, 0.0), "floor"])
def test_a_gait_told_a_malformed_ground_point_names_it(robot, bad):
    from controllers.gaits.stand import StandGait
    from controllers.gaits.static_walk import StaticWalkGait

    for gait in (StandGait, StaticWalkGait):
        with pytest.raises(ValueError, match="ground_point must be a finite 3-vector"):
            gait(robot, ground_point=bad)
