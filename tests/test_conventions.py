"""MuJoCo ↔ Pinocchio conversions are exact inverses of each other."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from quad_env.sim.conventions import quat_wxyz_to_xyzw, quat_xyzw_to_wxyz, rotation_from_wxyz


@pytest.mark.parametrize("seed", range(10))
def test_configuration_velocity_and_torque_round_trips_are_exact(engine_map, seed):
    rng = np.random.default_rng(seed)
    qpos = rng.normal(size=19)
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    qvel = rng.normal(size=18)
    ctrl = rng.normal(size=12)
    assert np.array_equal(engine_map.q_to_mj(engine_map.q_to_pin(qpos)), qpos)
    back = engine_map.v_to_mj(qpos, engine_map.v_to_pin(qpos, qvel))
    np.testing.assert_allclose(back, qvel, rtol=0, atol=1e-14)
    assert np.array_equal(engine_map.torques_to_ctrl(engine_map.ctrl_to_torques(ctrl)), ctrl)
    written = np.full(12, np.nan)
    engine_map.torques_into_ctrl(engine_map.ctrl_to_torques(ctrl), written)
    assert np.array_equal(written, ctrl)


def test_velocity_transform_matches_the_vector_conversion(engine_map):
    rng = np.random.default_rng(3)
    qpos = rng.normal(size=19)
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    qvel = rng.normal(size=18)
    np.testing.assert_allclose(engine_map.velocity_transform(qpos) @ qvel, engine_map.v_to_pin(qpos, qvel), atol=1e-14)


def test_quaternion_reordering_and_rotation_agree_with_mujoco():
    rng = np.random.default_rng(4)
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    assert np.array_equal(quat_xyzw_to_wxyz(quat_wxyz_to_xyzw(quat)), quat)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    np.testing.assert_allclose(rotation_from_wxyz(quat), R.reshape(3, 3), atol=1e-15)


def test_joint_order_maps_mujoco_lf_rf_lh_rh_to_pinocchio_lf_lh_rf_rh(engine_map):
    # Controller order LF, LH, RF, RH; MuJoCo's is LF, RF, LH, RH (3 joints per leg).
    assert engine_map.joint_perm.tolist() == [0, 1, 2, 6, 7, 8, 3, 4, 5, 9, 10, 11]
