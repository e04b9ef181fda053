"""A foot sphere on a height field gets one contact, as on the floor: the merged step is MuJoCo's own step where
there is nothing to merge, leaves at most one active contact per foot, and the feet still carry the robot."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from quad_env.eval.bench import BENCH_TERRAIN
from quad_env.sim.hfield_contacts import HFIELD, SPHERE, exclude_duplicate_sphere_contacts, geom_kinds, step_merging_sphere_contacts
from quad_env.sim.scene import ScenarioConfig
from quad_env.sim.simulation import Simulation


def _standing_rough_sim() -> Simulation:
    sim = Simulation(ScenarioConfig(terrain=dict(BENCH_TERRAIN)))
    sim.reset()
    return sim


def test_with_nothing_to_merge_the_merged_step_is_mujocos_step_bit_for_bit():
    """No geom marked a sphere: the staged pipeline must reproduce mj_step exactly, contacts, warm starts and all
    (a MuJoCo whose step order changed fails here)."""
    sim = _standing_rough_sim()
    model = sim.model
    kinds = geom_kinds(model)
    no_spheres = np.where(kinds == SPHERE, 0, kinds).astype(np.int8)
    a, b = mujoco.MjData(model), mujoco.MjData(model)
    for d in (a, b):
        d.qpos[:], d.qvel[:] = sim.data.qpos, sim.data.qvel
    rng = np.random.default_rng(0)
    contacts = 0
    for _ in range(300):
        u = rng.normal(0.0, 15.0, model.nu)
        a.ctrl[:] = b.ctrl[:] = u
        mujoco.mj_step(model, a)
        step_merging_sphere_contacts(model, b, 1, no_spheres)
        contacts += a.ncon
        assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel)
        assert np.array_equal(a.qacc_warmstart, b.qacc_warmstart) and a.ncon == b.ncon
    assert contacts > 300 * 4  # the comparison ran with the robot on the ground


def test_of_a_spheres_contacts_with_a_height_field_only_the_deepest_stays_active():
    kinds = np.array([HFIELD, SPHERE, SPHERE, 0], dtype=np.int8)
    geom = np.array([[0, 1], [0, 1], [0, 2], [0, 3], [0, 3], [1, 0], [0, 2]], dtype=np.int32)
    dist = np.array([-0.001, -0.003, -0.002, -0.001, -0.004, -0.002, -0.002])
    exclude = np.zeros(7, dtype=np.int32)
    assert exclude_duplicate_sphere_contacts(geom, dist, exclude, kinds) == 3
    # sphere 1: the deepest of rows 0, 1, 5 is row 1; sphere 2: equal depths keep the first (row 2);
    # geom 3 is not a sphere (a box or a capsule rests along a face or a line): both its contacts stay.
    assert exclude.tolist() == [1, 0, 0, 0, 0, 1, 1]


def test_on_a_height_field_each_foot_has_at_most_one_active_contact_and_the_feet_carry_the_robot():
    from quad_env.eval.driver import run_controller
    from quad_env.eval.experiments.common import Settings, make_controller, make_env, make_gait

    scenario = ScenarioConfig(terrain=dict(BENCH_TERRAIN))
    env = make_env(scenario)
    log = run_controller(env, make_controller(Settings(progress=False)), make_gait(Settings(), scenario, "stand"), 2.0, 0, False)
    sim = env.sim
    d = sim.data
    active = [i for i in range(d.ncon) if d.contact.exclude[i] == 0 and d.contact.efc_address[i] >= 0]
    feet = [int(g) for i in active for g in d.contact.geom[i] if g in sim.foot_geom_ids]
    assert not log.fell
    assert sorted(feet) == sorted(set(feet)) and len(feet) == 4  # one contact per foot, all four down
    weight = 30.475 * 9.81
    assert np.sum(log.contact_measured[-1][:, 2]) == pytest.approx(weight, rel=0.02)
