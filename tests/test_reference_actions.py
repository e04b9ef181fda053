"""The residual trot's ``trot_references`` action table: per-leg footholds, apexes and swing durations, and the
torso's height and pitch, each doing what its name says on a plane and on terrain, and nothing at zero."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quad_env  # noqa: F401
from controllers.gaits.trot import TERRAIN_FREEZE_SHARE
from controllers.terrain.stairs import stairs
from quad_env.envs.residual_actions import (
    APEX_OFFSET_M,
    FOOTHOLD_OFFSET_M,
    REFERENCE_HEIGHT_OFFSET_M,
    REFERENCE_PITCH_OFFSET_RAD,
    SWING_TIME_OFFSET_S,
    knob_names,
)
from tests.test_trot import _gait

RESIDUAL = "quad_env/AnymalResidual-v0"
DT = 1.0 / 400.0
LF, LH, RF, RH = range(4)


def _drive(gait, seconds, adjust=None):
    """References every tick without a state (the commanded motion); ``adjust(gait, k)`` before tick k."""
    refs = []
    for k in range(int(round(seconds / DT))):
        if adjust is not None:
            adjust(gait, k)
        refs.append(gait.reference(k * DT))
    return refs


def test_the_references_table_has_eighteen_knobs_per_leg_then_the_torso():
    names = knob_names("trot", "trot_references")
    assert len(names) == 18 and names[:4] == ("foothold_dx_LF", "foothold_dx_LH", "foothold_dx_RF", "foothold_dx_RH")
    assert names[12] == "swing_time_LF" and names[-2:] == ("torso_dz", "torso_dpitch")


@pytest.mark.parametrize("terrain", ["plane", "stairs"])
def test_zero_leg_adjustments_are_the_analytic_trot_bit_for_bit(robot, terrain):
    ground = None if terrain == "plane" else stairs(rise_m=0.1, start_x_m=2.0)
    plain = _drive(_gait(robot, ground, vx_mps=0.5, yaw_rate_radps=0.3), 1.6)
    zeroed = _drive(_gait(robot, ground, vx_mps=0.5, yaw_rate_radps=0.3), 1.6,
                    lambda g, k: g.set_leg_adjustments(np.zeros((4, 2)), np.zeros(4), np.zeros(4)))
    for a, b in zip(plain, zeroed, strict=True):
        assert a.stance == b.stance
        np.testing.assert_array_equal(a.foot_pos, b.foot_pos)
        np.testing.assert_array_equal(a.torso_pos, b.torso_pos)


@pytest.mark.parametrize("terrain", ["plane", "stairs"])
def test_a_foothold_offset_moves_only_that_legs_touchdown_by_the_offset_in_the_heading_frame(robot, terrain):
    """LF's first swing with (+6, −4) cm: its last swing reference (past the horizontal blend) is the plain one moved
    by Rh (0.06, −0.04, 0), Rh the torso reference's heading at that tick (turning at 0.3 rad/s); RH, swinging
    beside it, is untouched. On stairs the flat landing before the first riser (2 m ahead) has no edge to move it,
    and the foothold is held from TERRAIN_FREEZE_SHARE of the swing: Rh is the heading at its last replanning."""
    ground = None if terrain == "plane" else stairs(rise_m=0.1, start_x_m=2.0)
    offset = np.array([0.06, -0.04])
    plain_gait = _gait(robot, ground, vx_mps=0.4, yaw_rate_radps=0.3)
    moved_gait = _gait(robot, ground, vx_mps=0.4, yaw_rate_radps=0.3)
    feet = np.zeros((4, 2))
    feet[LF] = offset
    moved_gait.set_leg_adjustments(feet, np.zeros(4), np.zeros(4))
    c = plain_gait.config
    end = c.start_s + c.swing_s - DT  # the last tick of the first pair's (LF + RH) swing
    plain, moved = _drive(plain_gait, end + DT / 2), _drive(moved_gait, end + DT / 2)
    assert not plain[-1].stance[LF] and not plain[-1].stance[RH]
    frozen = [k for k, r in enumerate(plain) if k * DT - c.start_s < TERRAIN_FREEZE_SHARE * c.swing_s]
    Rh = plain[-1 if terrain == "plane" else frozen[-1]].torso_rot
    shift = Rh[:, 0] * offset[0] + Rh[:, 1] * offset[1]
    np.testing.assert_allclose(moved[-1].foot_pos[LF] - plain[-1].foot_pos[LF], shift, atol=1e-12)
    np.testing.assert_array_equal(moved[-1].foot_pos[RH], plain[-1].foot_pos[RH])
    assert abs(shift[1]) > 0.01  # the heading has turned: the offset is not in world axes


def test_an_apex_offset_raises_only_that_legs_swing_peak(robot):
    gait = _gait(robot, vx_mps=0.3)
    apex = np.zeros(4)
    apex[RH] = 0.04
    gait.set_leg_adjustments(np.zeros((4, 2)), apex, np.zeros(4))
    c = gait.config
    refs = _drive(gait, c.start_s + c.swing_s)
    peak = {leg: max(r.foot_pos[leg][2] for r in refs if not r.stance[leg]) for leg in (LF, RH)}
    ground = refs[0].foot_pos[RH][2]
    assert peak[RH] - ground == pytest.approx(c.apex_m + 0.04, abs=2e-3)
    assert peak[LF] - ground == pytest.approx(c.apex_m, abs=2e-3)


@pytest.mark.parametrize("terrain", ["plane", "stairs"])
def test_a_swing_time_offset_moves_that_legs_touchdown_and_is_latched_at_its_lift_off(robot, terrain):
    """LF asked for −30 ms before its first lift-off lands 30 ms early; asking +30 ms in mid-swing changes nothing
    until its next swing, which lands 30 ms late. Its lift-offs stay on the schedule; LH, RF, RH are untouched."""
    ground = None if terrain == "plane" else stairs(rise_m=0.1, start_x_m=3.0)
    gait = _gait(robot, ground, vx_mps=0.2)
    c = gait.config
    mid_first = int(round((c.start_s + c.swing_s / 2) / DT))

    def adjust(g, k):
        swing = np.zeros(4)
        swing[LF] = -0.03 if k < mid_first else 0.03
        g.set_leg_adjustments(np.zeros((4, 2)), np.zeros(4), swing)

    refs = _drive(gait, c.start_s + 2 * c.period_s, adjust)
    stance = np.array([r.stance for r in refs])
    t = np.arange(len(refs)) * DT
    lifts = t[1:][stance[:-1, LF] & ~stance[1:, LF]]
    lands = t[1:][~stance[:-1, LF] & stance[1:, LF]]
    np.testing.assert_allclose(lifts, c.start_s + np.arange(2) * c.period_s, atol=DT * 1.01)
    np.testing.assert_allclose(lands - lifts, [c.swing_s - 0.03, c.swing_s + 0.03], atol=DT * 1.01)
    plain = np.array([r.stance for r in _drive(_gait(robot, ground, vx_mps=0.2), c.start_s + 2 * c.period_s)])
    np.testing.assert_array_equal(stance[:, 1:], plain[:, 1:])


@pytest.mark.parametrize("kwargs, match", [
    ({"foothold_offsets_m": np.zeros((4, 3))}, "foothold_offsets_m must be finite with shape"),
    ({"apex_offsets_m": np.array([np.nan, 0, 0, 0])}, "apex_offsets_m must be finite"),
    ({"apex_offsets_m": np.full(4, -0.2)}, "leave an apex <= 0 m"),
    ({"swing_offsets_s": np.full(4, 0.05)}, r"may grow by at most .* = 0.0350 s"),
    ({"swing_offsets_s": np.full(4, -0.3)}, "must keep each swing in"),
])
def test_bad_leg_adjustments_are_refused_naming_them(robot, kwargs, match):
    gait = _gait(robot)
    args = {"foothold_offsets_m": np.zeros((4, 2)), "apex_offsets_m": np.zeros(4), "swing_offsets_s": np.zeros(4)}
    with pytest.raises(ValueError, match=match):
        gait.set_leg_adjustments(**{**args, **kwargs})


def test_the_env_maps_each_knob_to_its_adjustment_and_the_torso_offsets_to_the_reference():
    env = gym.make(RESIDUAL, gait="trot", task="velocity", action_table="trot_references").unwrapped
    assert env.action_space.shape == (18,) and env.observation_structure["last_action"] == 18
    env.reset(seed=3)
    a = np.linspace(-1.0, 1.0, 18).astype(np.float32)
    env.step(a)
    adj = env._gait._leg_adj
    np.testing.assert_allclose(adj[:, 0], a[0:4] * FOOTHOLD_OFFSET_M, rtol=1e-6)
    np.testing.assert_allclose(adj[:, 1], a[4:8] * FOOTHOLD_OFFSET_M, rtol=1e-6)
    np.testing.assert_allclose(adj[:, 2], a[8:12] * APEX_OFFSET_M, rtol=1e-6)
    np.testing.assert_allclose(adj[:, 3], a[12:16] * SWING_TIME_OFFSET_S, rtol=1e-6)
    ref = env._last_ref
    adjusted = env._loop.adjust(ref)
    rise = adjusted.torso_pos - ref.torso_pos
    np.testing.assert_allclose(rise, ref.torso_rot @ np.array([0.0, 0.0, a[16] * REFERENCE_HEIGHT_OFFSET_M]),
                               atol=1e-9)
    pitch = float(a[17]) * REFERENCE_PITCH_OFFSET_RAD
    R = ref.torso_rot.T @ adjusted.torso_rot
    assert R[0, 2] == pytest.approx(np.sin(pitch), abs=1e-6) and R[1, 1] == pytest.approx(1.0, abs=1e-12)
    c = env._gait.config
    assert (c.period_s, c.apex_m, c.feedback_gain_s) == (env._base_config.period_s, env._base_config.apex_m,
                                                          env._base_config.feedback_gain_s)
    assert env.controller._adjustments == (1.0, 1.0, None)  # the gains and μ as configured


def test_random_reference_actions_keep_the_trot_finite_and_every_qp_row_enforced():
    """60 uniformly random steps of the whole table on velocity: finite observations and rewards, and the torques
    inside their limits (the QP's box)."""
    env = gym.make(RESIDUAL, gait="trot", task="velocity", action_table="trot_references").unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    limit = env.torque_env.scenario.motor_torque_limit_Nm
    for _ in range(60):
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 18).astype(np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        assert np.all(np.abs(env._last_out.tau) <= limit + 1e-6)
        if terminated or truncated:
            break
