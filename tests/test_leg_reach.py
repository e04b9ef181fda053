"""The terrain trot's leg reach: the reach against the model's straight knee, the reach-capped torso height, and
footholds that keep the level they were given."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from controllers.gaits.leg_reach import leg_reach, reach_caps, reach_correction
from controllers.terrain import safe_foothold_of, stairs


def test_the_reach_is_nine_tenths_of_the_straight_knee_distance_and_above_the_standing_one(robot):
    """The straight knee is measured here from the HFE and KFE joints' own placements, not from leg_reach's frames."""
    shoulders, reach = leg_reach(robot)
    model, data = robot.model, robot.create_data()
    for i, leg in enumerate(robot.legs):
        distances = []
        for knee in (None, 0.0):
            q = np.array(robot.nominal_q)
            if knee is not None:
                q[7 + 3 * i + 2] = knee
            pin.framesForwardKinematics(model, data, q)
            hfe = data.oMi[model.getJointId(f"{leg}_HFE")].translation
            assert np.allclose(hfe - q[:3], shoulders[i], atol=1e-12)  # the nominal base is upright
            foot = data.oMf[robot.foot_center_frame_ids[leg]].translation - [0.0, 0.0, robot.foot_radius]
            distances.append(np.linalg.norm(foot - hfe))
        standing, straight = distances
        assert reach[i] == pytest.approx(0.9 * straight, rel=1e-12) and standing < reach[i]
    assert reach == pytest.approx(np.full(4, 0.531), abs=1e-3)  # ANYmal B: 0.9 x 0.590 m, standing 0.488 m


def _attitude(pitch: float, yaw: float) -> np.ndarray:
    return pin.rpy.rpyToMatrix(0.0, pitch, yaw)


def test_each_legs_cap_puts_its_shoulder_at_its_reach_and_a_support_out_of_horizontal_reach_bounds_nothing(robot):
    shoulders, reach = leg_reach(robot)
    rng = np.random.default_rng(1)
    for _ in range(100):
        pos = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0])
        R = _attitude(rng.uniform(-0.5, 0.5), rng.uniform(-math.pi, math.pi))
        supports = pos + (R @ shoulders.T).T + rng.uniform(-0.2, 0.2, (4, 3)) - [0.0, 0.0, 0.45]
        caps = reach_caps(np.tile(pos, (4, 1)), R, supports, shoulders, reach)
        for i in range(4):
            at = np.array([pos[0], pos[1], caps[i]]) + R @ shoulders[i]
            assert np.linalg.norm(at - supports[i]) == pytest.approx(reach[i], abs=1e-9)
    far = np.tile([5.0, 5.0, 0.0], (4, 1))
    assert np.all(reach_caps(np.zeros((4, 3)), np.eye(3), far, shoulders, reach) == math.inf)


def test_the_reach_correction_brings_every_shoulder_within_reach_and_leaves_the_other_pairs_height(robot):
    """On stairs-like supports (±15 cm between legs): the correction lowers each pair's shoulders by exactly what its
    worst leg needs (the pair in reach not at all), and every shoulder ends within 1 cm of its reach (the pitch also
    moves the shoulders horizontally: up to 8.5 mm here)."""
    shoulders, reach = leg_reach(robot)
    rng = np.random.default_rng(2)
    corrected = 0
    for _ in range(200):
        yaw, pitch = rng.uniform(-math.pi, math.pi), rng.uniform(-0.4, 0.4)
        pos = np.array([0.0, 0.0, 0.5])
        R = _attitude(pitch, yaw)
        supports = pos + (R @ shoulders.T).T + rng.uniform(-0.15, 0.15, (4, 3)) - [0.0, 0.0, 0.5]
        caps = reach_caps(np.tile(pos, (4, 1)), R, supports, shoulders, reach)
        drop, tilt = reach_correction(pos[2], pitch, caps, shoulders)
        R2 = _attitude(pitch + tilt, yaw)
        before = pos + (R @ shoulders.T).T
        after = pos - [0.0, 0.0, drop] + (R2 @ shoulders.T).T
        assert np.all(np.linalg.norm(after - supports, axis=1) <= reach + 0.01)
        front = shoulders[:, 0] > 0
        for pair in (front, ~front):
            need = max(0.0, float(np.max(pos[2] - caps[pair])))
            assert after[pair, 2] - before[pair, 2] == pytest.approx(np.full(2, -need), abs=1e-9)
        corrected += drop > 0.01
    assert corrected > 20  # the draws did put legs out of reach
    assert reach_correction(0.5, 0.2, np.full(4, 0.6), shoulders) == (0.0, 0.0)


def test_a_foothold_given_a_level_stays_on_that_tread_away_from_its_edges():
    terrain = stairs(0.15, 0.3, 6, "up", start_x_m=1.0)
    lower = terrain.height(1.15, 0.0)
    p = safe_foothold_of(terrain, np.array([1.31, 0.1]), 0.07, level_m=lower)  # just past the riser, held below it
    assert terrain.height(*p) == pytest.approx(lower) and terrain.edge_distance(p[None, :])[0] >= 0.07 - 1e-9
    assert p[0] == pytest.approx(1.23, abs=0.006)
    q = safe_foothold_of(terrain, np.array([1.31, 0.1]), 0.07)  # without a level: the riser's own side
    assert terrain.height(*q) == pytest.approx(lower + 0.15)
    inside = np.array([1.15, 0.1])  # on the level and away from edges: unchanged
    assert np.array_equal(safe_foothold_of(terrain, inside, 0.07, level_m=lower), inside)
