"""Pinocchio and MuJoCo, loaded from the same URDF, describe the same robot.

Every comparison goes through ``quad_env.sim.conventions.EngineMap``; a map with a wrong joint order or a
wrong quaternion convention must make them disagree.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from controllers.robots.legs import LEGS
from quad_env.sim.conventions import EngineMap
from tests.conftest import random_configuration

SEEDS = range(12)


def _set_mj(mj_model, data, emap: EngineMap, q, v, tau):
    data.qpos[:] = emap.q_to_mj(q)
    data.qvel[:] = emap.v_to_mj(data.qpos, v)
    data.ctrl[:] = emap.torques_to_ctrl(tau)
    mujoco.mj_forward(mj_model, data)


def _foot_position_error(robot, mj_model, emap: EngineMap, q) -> float:
    data = mujoco.MjData(mj_model)
    _set_mj(mj_model, data, emap, q, np.zeros(18), np.zeros(12))
    pdata = robot.create_data()
    pin.framesForwardKinematics(robot.model, pdata, q)
    err = 0.0
    for leg in LEGS:
        p_mj = data.site_xpos[mj_model.site(f"{leg}_FOOT").id]
        p_pin = pdata.oMf[robot.foot_frame_ids[leg]].translation
        err = max(err, float(np.abs(p_mj - p_pin).max()))
    return err


def test_total_mass_is_the_same_in_both_engines(robot, mj_model):
    assert robot.mass == pytest.approx(float(mj_model.body_mass.sum()), abs=1e-9)
    assert robot.mass == pytest.approx(30.475, abs=1e-3)


@pytest.mark.parametrize("seed", SEEDS)
def test_every_foot_position_agrees_to_a_nanometre(robot, mj_model, engine_map, seed):
    q = random_configuration(robot.model, np.random.default_rng(seed))
    assert _foot_position_error(robot, mj_model, engine_map, q) < 1e-9


@pytest.mark.parametrize("seed", SEEDS)
def test_mass_matrices_agree_after_the_velocity_frame_and_joint_order_conversion(robot, mj_model, engine_map, seed):
    q = random_configuration(robot.model, np.random.default_rng(seed))
    data = mujoco.MjData(mj_model)
    _set_mj(mj_model, data, engine_map, q, np.zeros(18), np.zeros(12))
    M_mj = np.zeros((18, 18))
    mujoco.mj_fullM(mj_model, data, M_mj)
    M_pin = pin.crba(robot.model, robot.create_data(), q)
    M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
    T = engine_map.velocity_transform(data.qpos)
    rel = np.abs(M_mj - T.T @ M_pin @ T).max() / np.abs(M_mj).max()
    assert rel <= 1e-5


@pytest.mark.parametrize("seed", SEEDS)
def test_free_floating_accelerations_agree_under_random_torques(robot, mj_model, engine_map, seed):
    rng = np.random.default_rng(100 + seed)
    q = random_configuration(robot.model, rng)
    v = rng.normal(0.0, 1.0, 18)
    tau = rng.uniform(-40.0, 40.0, 12)
    data = mujoco.MjData(mj_model)
    _set_mj(mj_model, data, engine_map, q, v, tau)
    assert data.ncon == 0 and np.all(data.qfrc_constraint == 0)
    a_pin = pin.aba(robot.model, robot.create_data(), q, v, np.r_[np.zeros(6), tau])
    a_mj = engine_map.a_to_pin(data.qpos, data.qvel, data.qacc)
    assert np.abs(a_pin - a_mj).max() <= 1e-6 * np.abs(a_pin).max()


@pytest.mark.parametrize("seed", SEEDS)
def test_foot_jacobians_agree(robot, mj_model, engine_map, seed):
    q = random_configuration(robot.model, np.random.default_rng(200 + seed))
    data = mujoco.MjData(mj_model)
    _set_mj(mj_model, data, engine_map, q, np.zeros(18), np.zeros(12))
    pdata = robot.create_data()
    pin.computeJointJacobians(robot.model, pdata, q)
    pin.updateFramePlacements(robot.model, pdata)
    T = engine_map.velocity_transform(data.qpos)
    for leg in LEGS:
        jac_mj = np.zeros((3, 18))
        mujoco.mj_jacSite(mj_model, data, jac_mj, None, mj_model.site(f"{leg}_FOOT_CENTER").id)
        fid = robot.foot_center_frame_ids[leg]
        jac_pin = pin.getFrameJacobian(robot.model, pdata, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        assert np.abs(jac_mj - jac_pin @ T).max() < 1e-9


def test_a_flipped_joint_order_breaks_the_agreement(robot, mj_model, engine_map):
    wrong = dataclasses.replace(engine_map, joint_perm=np.arange(12), actuator_perm=np.arange(12))
    q = random_configuration(robot.model, np.random.default_rng(7))
    assert _foot_position_error(robot, mj_model, engine_map, q) < 1e-9
    assert _foot_position_error(robot, mj_model, wrong, q) > 1e-2


def test_a_wrong_quaternion_convention_breaks_the_agreement(robot, mj_model, engine_map):
    class NoReorder(EngineMap):
        def q_to_mj(self, q):
            qpos = super().q_to_mj(q)
            qpos[3:7] = q[3:7]  # x, y, z, w copied as if it were w, x, y, z
            return qpos

    wrong = NoReorder(engine_map.joint_perm, engine_map.actuator_perm)
    q = random_configuration(robot.model, np.random.default_rng(8))
    assert _foot_position_error(robot, mj_model, wrong, q) > 1e-2
