"""Every robot of controllers.robots: its MuJoCo and Pinocchio models (from the same URDF text) agree, its spec is
read from the URDF, its nominal posture is what the spec says, and bad names are refused."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from controllers.dynamics.model import default_robot_model
from controllers.robots import ANYMAL_B, ROBOTS, gain_scale, robot_spec
from controllers.wbc.config import ControllerConfig
from quad_env.sim.conventions import EngineMap
from quad_env.sim.model import robot_mjspec
from tests.conftest import random_configuration

NAMES = sorted(ROBOTS)


@pytest.fixture(scope="module", params=NAMES)
def engines(request):
    spec = robot_spec(request.param)
    mj = robot_mjspec(spec).compile()
    return default_robot_model(spec.name), mj, EngineMap.from_model(mj, spec.joint_names)


def _set_mj(mj_model, data, emap, q, v=None):
    data.qpos[:] = emap.q_to_mj(q)
    data.qvel[:] = 0.0 if v is None else emap.v_to_mj(data.qpos, v)
    mujoco.mj_forward(mj_model, data)


def test_both_engines_weigh_the_robot_the_same(engines):
    robot, mj, _ = engines
    assert robot.mass == pytest.approx(float(mj.body_mass.sum()), abs=1e-8)
    assert robot.mass == pytest.approx({"anymal_b": 30.475, "anymal_c": 52.135}[robot.spec.name], abs=1e-3)


@pytest.mark.parametrize("seed", range(6))
def test_mass_matrices_agree_to_1e_6_relative_at_random_configurations(engines, seed):
    robot, mj, emap = engines
    q = random_configuration(robot.model, np.random.default_rng(seed))
    data = mujoco.MjData(mj)
    _set_mj(mj, data, emap, q)
    nv = robot.model.nv
    M_mj = np.zeros((nv, nv))
    mujoco.mj_fullM(mj, data, M_mj)
    M_pin = pin.crba(robot.model, robot.create_data(), q)
    M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
    T = emap.velocity_transform(data.qpos)
    tol = {"anymal_b": 1e-5, "anymal_c": 1e-6}[robot.spec.name]  # B: its dummy base inertia differs by 1e-6
    assert np.abs(M_mj - T.T @ M_pin @ T).max() / np.abs(M_mj).max() <= tol


@pytest.mark.parametrize("seed", range(6))
def test_foot_positions_and_sphere_centres_agree_to_a_nanometre(engines, seed):
    robot, mj, emap = engines
    q = random_configuration(robot.model, np.random.default_rng(50 + seed))
    data = mujoco.MjData(mj)
    _set_mj(mj, data, emap, q)
    pdata = robot.create_data()
    pin.framesForwardKinematics(robot.model, pdata, q)
    for leg in robot.legs:
        for site, fid in ((f"{leg}_FOOT", robot.foot_frame_ids[leg]), (f"{leg}_FOOT_CENTER", robot.foot_center_frame_ids[leg])):
            np.testing.assert_allclose(data.site_xpos[mj.site(site).id], pdata.oMf[fid].translation, atol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_free_floating_accelerations_agree_under_random_torques(engines, seed):
    robot, mj, emap = engines
    rng = np.random.default_rng(100 + seed)
    q = random_configuration(robot.model, rng)
    lo, hi = robot.model.lowerPositionLimit[7:], robot.model.upperPositionLimit[7:]
    q[7:] = rng.uniform(np.maximum(lo, -np.pi) + 0.05, np.minimum(hi, np.pi) - 0.05)  # inside the joint limits
    v = rng.normal(0.0, 1.0, robot.model.nv)
    tau = rng.uniform(-robot.spec.torque_limit_Nm, robot.spec.torque_limit_Nm, robot.spec.n_joints)
    data = mujoco.MjData(mj)
    data.ctrl[:] = emap.torques_to_ctrl(tau)
    _set_mj(mj, data, emap, q, v)
    assert data.ncon == 0 and np.all(data.qfrc_constraint == 0)  # free floating, no joint limit active
    a_pin = pin.aba(robot.model, robot.create_data(), q, v, np.r_[np.zeros(6), tau])
    a_mj = emap.a_to_pin(data.qpos, data.qvel, data.qacc)
    assert np.abs(a_pin - a_mj).max() <= 1e-6 * np.abs(a_pin).max()


def test_each_foot_has_exactly_one_colliding_geom_its_sphere(engines):
    robot, mj, _ = engines
    contact = robot.spec.foot_contact()
    for leg in robot.legs:
        body = mj.body(robot.spec.foot_link(leg)).id
        colliding = [g for g in range(mj.ngeom) if mj.geom_bodyid[g] == body and mj.geom_contype[g]]
        assert len(colliding) == 1 and mj.geom_type[colliding[0]] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert mj.geom_size[colliding[0], 0] == pytest.approx(contact.radius)
    assert robot.foot_radius == contact.radius


def test_the_nominal_posture_stands_the_base_at_the_specs_height_with_the_feet_under_the_hips(engines):
    robot, _, _ = engines
    q = np.array(robot.nominal_q)
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, q)
    for leg in robot.legs:
        centre = data.oMf[robot.foot_center_frame_ids[leg]].translation
        hfe = data.oMi[robot.model.getJointId(f"{leg}_HFE")].translation
        assert -(centre[2] - robot.foot_radius) == pytest.approx(robot.spec.standing_height_m, abs=1e-3)
        assert centre[0] == pytest.approx(hfe[0], abs=2e-3)


def test_the_gain_rule_scales_every_impedance_gain_by_the_mass_ratio():
    assert gain_scale(default_robot_model("anymal_b").mass) == 1.0
    c = default_robot_model("anymal_c")
    cfg, ref = ControllerConfig.for_robot(c), ControllerConfig()
    k = c.mass / default_robot_model("anymal_b").mass
    np.testing.assert_allclose(cfg.torso.K, k * ref.torso.K)
    np.testing.assert_allclose(cfg.torso.D, k * ref.torso.D)
    np.testing.assert_allclose(cfg.swing.K_N_per_m, k * np.array(ref.swing.K_N_per_m))
    assert cfg.torque_limit_Nm == 80.0 and ControllerConfig.for_robot(default_robot_model()) == ref


def test_an_unknown_robot_is_refused_naming_the_accepted_ones():
    import gymnasium as gym

    import quad_env  # noqa: F401
    from quad_env.sim.scene import ScenarioConfig

    for make in (lambda: robot_spec("go1"), lambda: ScenarioConfig(robot="go1"),
                 lambda: gym.make("quad_env/AnymalTorque-v0", robot="go1")):
        with pytest.raises(ValueError, match=r"unknown robot 'go1'; expected one of \['anymal_b', 'anymal_c'\]"):
            make()


def test_anymal_b_is_the_default_everywhere():
    assert robot_spec() is ANYMAL_B and default_robot_model().spec is ANYMAL_B
