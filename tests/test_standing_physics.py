"""Physics of the scene under a simple joint-space PD (a test fixture, not the product's controller)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.robots.legs import nominal_joint_vector
from quad_env.sim.scene import Push, ScenarioConfig
from quad_env.sim.simulation import Simulation

G = 9.81


WIDE_STANCE = np.array([0.0, 0.4, -0.8, 0.0, -0.4, 0.8] * 2)
"""Feet 12 cm outside the hips: a joint PD needs the wider support on the 30° slope."""


def _hold(sim: Simulation, seconds: float, record=None, q0=None) -> None:
    """Joint PD around a posture (nominal by default): tau = Kp (q0 - q) - Kd qdot."""
    q0 = np.array(nominal_joint_vector()) if q0 is None else q0
    for _ in range(round(seconds * sim.scenario.control_hz)):
        state = sim.robot_state()
        sim.step(300.0 * (q0 - state.joint_positions) - 8.0 * state.joint_velocities)
        if record is not None:
            record(sim)


@pytest.mark.parametrize("payload_kg", [0.0, 10.0])
def test_standing_robot_rests_on_four_feet_carrying_its_weight(payload_kg):
    sim = Simulation(ScenarioConfig(payload_kg=payload_kg))
    sim.reset()
    _hold(sim, 2.0)
    forces = sim.contact_forces()
    assert np.all(forces[:, 2] > 20.0), f"every foot must be loaded, got {forces[:, 2]}"
    weight = (sim.robot_mass_kg + payload_kg) * G
    assert forces[:, 2].sum() == pytest.approx(weight, rel=0.01)
    assert not sim.fallen()


def test_only_the_four_feet_touch_the_ground_when_standing():
    sim = Simulation(ScenarioConfig())
    sim.reset()
    _hold(sim, 1.0)
    total = sim.total_contact_force()
    np.testing.assert_allclose(sim.contact_forces().sum(axis=0), total, atol=1e-6)


def test_robot_does_not_slide_on_a_30_degree_plane_with_mu_1():
    sim = Simulation(ScenarioConfig(slope_deg=30.0, floor_mu=1.0))
    sim.reset(qpos=sim.standing_qpos(WIDE_STANCE))
    _hold(sim, 1.5, q0=WIDE_STANCE)
    feet_before = sim.foot_positions()
    _hold(sim, 2.0, q0=WIDE_STANCE)
    drift = np.linalg.norm(sim.foot_positions() - feet_before, axis=1)
    assert drift.max() < 2e-3, f"feet drifted {drift} m in 2 s"
    forces = sim.contact_forces()
    n = sim.ground_normal
    assert forces.sum(axis=0) @ np.array([0, 0, 1.0]) == pytest.approx(sim.robot_mass_kg * G, rel=0.01)
    tangential = forces - np.outer(forces @ n, n)
    # The slope asks for tan(30°) ≈ 0.58 of friction overall.
    ratio = np.linalg.norm(tangential.sum(axis=0)) / (forces @ n).sum()
    assert ratio == pytest.approx(np.tan(np.radians(30.0)), rel=0.02)


def test_a_scheduled_30N_push_is_exactly_that_wrench_on_the_torso():
    push = Push(start_s=1.0, duration_s=1.5, force_N=(0.0, 0.0, -30.0))
    sim = Simulation(ScenarioConfig(pushes=(push,)))
    sim.reset()
    seen = []
    _hold(sim, 0.9, record=lambda s: seen.append(s.data.xfrc_applied[s.torso_id].copy()))
    assert np.all(np.array(seen) == 0.0)
    _hold(sim, 1.1)  # well inside the push, after settling
    np.testing.assert_array_equal(sim.data.xfrc_applied[sim.torso_id], [0, 0, -30.0, 0, 0, 0])
    others = np.delete(sim.data.xfrc_applied, sim.torso_id, axis=0)
    assert np.all(others == 0.0), "the push acts on the torso only"
    assert sim.contact_forces()[:, 2].sum() == pytest.approx(sim.robot_mass_kg * G + 30.0, rel=0.01)
    _hold(sim, 1.0)  # push over at t = 2.5 s
    assert np.all(sim.data.xfrc_applied == 0.0)
    assert sim.contact_forces()[:, 2].sum() == pytest.approx(sim.robot_mass_kg * G, rel=0.01)


def test_payload_ramp_changes_the_weight_on_the_feet():
    sim = Simulation(ScenarioConfig(payload_kg=10.0, payload_start_s=1.0, payload_ramp_s=1.0))
    sim.reset()
    _hold(sim, 0.9)
    assert sim.contact_forces()[:, 2].sum() == pytest.approx(sim.robot_mass_kg * G, rel=0.01)
    _hold(sim, 1.6)
    assert sim.contact_forces()[:, 2].sum() == pytest.approx((sim.robot_mass_kg + 10.0) * G, rel=0.01)


def test_on_a_slope_the_nominal_legs_stand_along_gravity():
    """At reset on 30°, each foot centre is straight below its HFE joint in world (not along the normal)."""
    import mujoco

    sim = Simulation(ScenarioConfig(slope_deg=30.0))
    sim.reset()
    mujoco.mj_kinematics(sim.model, sim.data)
    feet = sim.data.site_xpos[sim.foot_center_site_ids]
    hfe = np.array([sim.data.xanchor[sim.model.joint(f"{leg}_HFE").id] for leg in ("LF", "LH", "RF", "RH")])
    np.testing.assert_allclose(feet[:, 0], hfe[:, 0], atol=2e-3)
    gap = feet @ sim.ground_normal - sim.foot_radius
    assert np.all((gap > 0) & (gap < 1e-3)), gap


def _contact_forces_by_mj_contact_force(sim: Simulation, geom_ids) -> np.ndarray:
    """Reference: MuJoCo's own mj_contactForce, contact by contact, rotated to world (force on geom2)."""
    import mujoco

    out = np.zeros((len(geom_ids), 3))
    wrench = np.zeros(6)
    for i in range(sim.data.ncon):
        con = sim.data.contact[i]
        for k, g in enumerate(geom_ids):
            if g in (con.geom1, con.geom2):
                mujoco.mj_contactForce(sim.model, sim.data, i, wrench)
                f = con.frame.reshape(3, 3).T @ wrench[:3]
                out[k] += f if g == con.geom2 else -f
                break
    return out


def test_contact_forces_equal_mujocos_mj_contact_force_while_standing_and_collapsing():
    sim = Simulation(ScenarioConfig(slope_deg=10.0, floor_mu=0.6))
    sim.reset()
    q0 = np.array(nominal_joint_vector())
    checked = 0
    for tick in range(1200):
        # PD for 1 s, then limp: the robot collapses and its shanks, thighs and base touch the floor too.
        state = sim.robot_state()
        pd = 300.0 * (q0 - state.joint_positions) - 8.0 * state.joint_velocities
        sim.step(pd if tick < 400 else np.zeros(12))
        if tick % 25 == 0 and sim.data.ncon:
            np.testing.assert_allclose(sim.contact_forces(), _contact_forces_by_mj_contact_force(sim, sim.foot_geom_ids),
                                       atol=1e-9)
            np.testing.assert_allclose(sim.total_contact_force(),
                                       -_contact_forces_by_mj_contact_force(sim, [sim.floor_id])[0], atol=1e-9)
            checked += 1
    assert checked > 30
    assert sim.data.ncon > 4  # the collapse put more than the feet on the floor
