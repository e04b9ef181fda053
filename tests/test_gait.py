"""The static walk's references are smooth, consistent in their derivatives, and unload a leg before it lifts."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.gaits.static_walk import StaticWalkGait, WalkConfig
from controllers.robots.legs import LEGS
from controllers.state import RobotState

DT = 1e-5
FIELDS = (("torso_pos", "torso_vel"), ("torso_vel", "torso_acc"), ("foot_pos", "foot_vel"), ("foot_vel", "foot_acc"))


def _gait(robot, config: WalkConfig, normal=(0.0, 0.0, 1.0)) -> StaticWalkGait:
    gait = StaticWalkGait(robot, config, normal)
    q = np.array(robot.nominal_q)
    q[2] = 0.5
    gait.reset(RobotState(q=q, v=np.zeros(18), t=0.0))
    return gait


@pytest.mark.parametrize("config,normal", [
    (WalkConfig(), (0.0, 0.0, 1.0)),
    (WalkConfig(vx_mps=0.04, vy_mps=0.015, yaw_rate_radps=0.04), (np.sin(0.3), 0.0, np.cos(0.3))),
])
def test_reference_velocities_and_accelerations_are_the_time_derivatives_of_the_reference(robot, config, normal):
    gait = _gait(robot, config, normal)
    # Off the CoM spline's knots (mid-swing, 1.125 + 0.8 k s), where the jerk jumps and a central difference of the
    # velocity is off by DT·Δjerk (t = 0.013 + 0.071·72 = 5.125 s is one).
    times = np.arange(0.0131, 6.0, 0.071)
    swings_checked = 0
    for t in times:
        mid = gait.reference(t)
        lo, hi = gait.reference(t - DT), gait.reference(t + DT)
        if lo.stance != mid.stance or hi.stance != mid.stance:
            continue
        swings_checked += not all(mid.stance)
        for x, dx in FIELDS:
            fd = (getattr(hi, x) - getattr(lo, x)) / (2 * DT)
            rows = [i for i in range(4) if not mid.stance[i]] if x.startswith("foot") else slice(None)
            np.testing.assert_allclose(getattr(mid, dx)[rows], fd[rows], atol=2e-5 * max(1.0, np.abs(fd).max()),
                                       err_msg=f"{dx} at t={t:.3f}")
        # Yaw rate: R_des(t+dt) R_des(t−dt)ᵀ ≈ exp([ω] 2dt).
        dR = hi.torso_rot @ lo.torso_rot.T
        omega = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / (4 * DT)
        if t > config.start_s + 1e-3:
            np.testing.assert_allclose(mid.torso_angvel, omega, atol=1e-6)
    assert swings_checked >= 10  # the swing-foot rows were exercised, not only four-stance ticks


def test_swing_foot_leaves_and_lands_with_zero_velocity_and_acceleration(robot):
    config = WalkConfig()
    gait = _gait(robot, config)
    t_lift = config.start_s + config.shift_s
    for t in (t_lift + 1e-9, t_lift + config.swing_s - 1e-9):
        ref = gait.reference(t)
        leg = ref.stance.index(False)
        assert LEGS[leg] == config.order[0]
        assert np.abs(ref.foot_vel[leg]).max() < 1e-6
        assert np.abs(ref.foot_acc[leg]).max() < 1e-4
    mid = gait.reference(t_lift + 0.5 * config.swing_s)
    leg = mid.stance.index(False)
    # Apex: the bump's height above the lift-off point (minus the touchdown depth's half).
    lift = gait.reference(t_lift + 1e-9).foot_pos[leg]
    assert mid.foot_pos[leg, 2] - lift[2] == pytest.approx(config.apex_m - 0.5 * config.touchdown_depth_m, abs=2e-3)


def test_a_leg_is_unloaded_to_one_newton_before_lift_off_and_bounds_stay_ordered(robot):
    config = WalkConfig()
    gait = _gait(robot, config)
    t_lift = config.start_s + config.shift_s
    leg = LEGS.index(config.order[0])
    before = gait.reference(t_lift - 1e-9)
    assert before.stance[leg] and before.f_max_N[leg] == pytest.approx(1.0)
    assert before.f_min_N[leg] == pytest.approx(0.0, abs=1e-6)
    assert gait.reference(t_lift - config.unload_s - 1e-3).f_max_N[leg] == config.f_max_N
    for t in np.arange(0.0, 8.0, 0.0025):
        ref = gait.reference(t)
        assert sum(ref.stance) >= 3
        assert np.all(ref.f_min_N >= 0) and np.all(ref.f_min_N <= ref.f_max_N + 1e-12)


def test_a_packed_reference_is_read_only_and_refuses_nan_naming_the_field(robot):
    from controllers.gaits.walk_reference import PACKED_FIELDS

    gait = _gait(robot, WalkConfig())
    ref = gait.reference(1.3)
    assert not ref.torso_pos.flags.writeable and not ref.foot_acc.flags.writeable
    buffer = np.zeros(65)
    buffer[9:18] = np.eye(3).ravel()
    buffer[40] = np.nan  # foot_vel
    with pytest.raises(ValueError, match="foot_vel"):
        ref.with_packed((True,) * 4, buffer, PACKED_FIELDS)


def test_a_torso_offset_changes_only_the_torso_pose_of_the_reference(robot):
    ref = _gait(robot, WalkConfig()).reference(1.7)
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    moved = ref.with_torso(ref.torso_pos + 0.01, ref.torso_rot @ R)
    np.testing.assert_array_equal(moved.torso_pos, ref.torso_pos + 0.01)
    np.testing.assert_array_equal(moved.torso_rot, ref.torso_rot @ R)
    assert not moved.torso_pos.flags.writeable and not moved.torso_rot.flags.writeable
    for name in ("torso_vel", "torso_acc", "torso_angvel", "foot_pos", "foot_vel", "foot_acc", "normals", "f_min_N"):
        assert getattr(moved, name) is getattr(ref, name)
    assert moved.stance == ref.stance
    with pytest.raises(ValueError, match="NaN"):
        ref.with_torso(np.array([0.0, np.nan, 0.5]), ref.torso_rot)


def test_a_packed_reference_shares_the_base_fields_and_refuses_a_stance_of_one_foot(robot):
    from controllers.gaits.walk_reference import PACKED_FIELDS

    ref = _gait(robot, WalkConfig()).reference(1.3)
    buffer = np.zeros(65)
    buffer[9:18] = np.eye(3).ravel()
    buffer[0:3] = [0.1, 0.2, 0.5]
    packed = ref.with_packed([True, False, True, True], buffer, PACKED_FIELDS)
    assert packed.stance == (True, False, True, True) and all(type(s) is bool for s in packed.stance)
    assert packed.normals is ref.normals and packed.torso_angacc is ref.torso_angacc
    np.testing.assert_array_equal(packed.torso_pos, [0.1, 0.2, 0.5])
    assert packed.torso_rot.shape == (3, 3) and packed.foot_pos.shape == (4, 3)
    with pytest.raises(ValueError, match="at least 2 stance feet, got 1"):
        ref.with_packed((True, False, False, False), np.zeros(65), PACKED_FIELDS)


@pytest.mark.parametrize("command", [(0.15, 0.0, 0.0), (-0.1, 0.0, 0.0), (0.0, 0.1, 0.0), (0.0, 0.0, 0.3),
                                     (0.1, 0.02, 0.05)])
def test_a_command_outside_the_measured_walking_envelope_is_refused_naming_it(command):
    with pytest.raises(ValueError, match=r"outside the static walk's measured envelope .*0.1 m/s forward"):
        WalkConfig(vx_mps=command[0], vy_mps=command[1], yaw_rate_radps=command[2])


def test_the_envelopes_corners_are_accepted():
    from controllers.gaits.static_walk import WALK_ENVELOPE

    e = WALK_ENVELOPE
    for vx, vy, w in ((e.vx_forward_mps, 0, 0), (-e.vx_backward_mps, 0, 0), (0, e.vy_mps, 0),
                      (0, 0, -e.yaw_rate_radps), (0.05, 0.025, 0.0)):
        WalkConfig(vx_mps=vx, vy_mps=vy, yaw_rate_radps=w)
