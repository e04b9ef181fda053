"""Walking on terrain: footholds on the surface and away from edges, swings that clear the ground, the torso that
follows the footholds, the terrain experiment's metrics; slow: the terrain issue's stairs and rough ground."""

from __future__ import annotations

import json

import numpy as np
import pytest

from controllers.gaits.geometry import TERRAIN_EDGE_MARGIN_M
from controllers.gaits.static_walk import StaticWalkGait, WalkConfig
from controllers.state import RobotState
from controllers.terrain import blocks, safe_foothold_of, stairs
from quad_env.eval.experiments.terrain import STAIRS, TerrainJob, swing_collisions


def _standing(robot, terrain, gait):
    """``gait`` reset with the robot standing in its nominal posture on the terrain at the origin."""
    q = np.array(robot.nominal_q)
    q[2] = robot.spec.standing_height_m + terrain.height(0.0, 0.0)
    gait.reset(RobotState(q=q, v=np.zeros(18), t=0.0))
    return gait


def _walk(robot, terrain, vx=0.1):
    return _standing(robot, terrain, StaticWalkGait(robot, WalkConfig(vx_mps=vx), terrain=terrain))


def test_on_stairs_every_planned_foothold_is_on_a_tread_away_from_the_risers_and_the_torso_climbs(robot):
    terrain = stairs(0.1, 0.3, 6, "up")
    gait = _walk(robot, terrain)
    assert gait.terrain_aware
    refs = [gait.reference(t) for t in np.arange(0.0, 30.0, 0.05)]
    for step in gait._steps:
        p = gait._world(step.target)
        assert p[2] == pytest.approx(terrain.height(p[0], p[1]) - 0.0, abs=1e-9)  # on the surface
        assert terrain.edge_distance(p[None, :2])[0] >= TERRAIN_EDGE_MARGIN_M + robot.foot_radius - 1e-9
    z = np.array([r.torso_pos[2] for r in refs])
    assert z[-1] == pytest.approx(0.6 + robot.spec.standing_height_m, abs=0.02)  # on the top landing
    pitch = [np.arctan2(-r.torso_rot[2, 0], r.torso_rot[0, 0]) for r in refs]
    assert min(pitch) < -0.15  # nose up on the flight (18° slope), level before and after
    assert abs(pitch[0]) < 1e-9 and abs(pitch[-1]) < 0.01


def test_a_swing_over_a_riser_keeps_its_foot_above_the_step(robot):
    terrain = stairs(0.1, 0.3, 6, "up")
    gait = _walk(robot, terrain)
    for t in np.arange(0.0, 30.0, 0.0025):
        ref = gait.reference(t)
        for leg in range(4):
            if not ref.stance[leg]:
                p = ref.foot_pos[leg]
                assert p[2] >= terrain.height(p[0], p[1]) - 0.002 - 1e-9, f"foot {leg} below the ground at {t:.4f} s"


def _trot(robot, terrain, vx):
    from controllers.gaits.trot import TrotConfig, TrotGait

    return _standing(robot, terrain, TrotGait(robot, TrotConfig(vx_mps=vx), terrain=terrain))


def test_the_trot_on_blocks_lands_on_the_surface_away_from_edges_and_its_swings_clear_the_blocks(robot):
    terrain = blocks(0.05, 0.3, 0.2, seed=0)
    gait = _trot(robot, terrain, 0.4)
    assert gait.terrain_aware
    margin = TERRAIN_EDGE_MARGIN_M + robot.foot_radius
    raised = 0
    for t in np.arange(0.0, 12.0, 0.0025):
        ref = gait.reference(t)
        for leg in range(4):
            if ref.stance[leg]:
                continue
            p = ref.foot_pos[leg]
            ground = terrain.heights_and_normals(p[None, :2] + robot.foot_radius * np.array(
                [[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]))[0].max()
            sw = gait._leg_swing_s(t, leg) / gait.config.swing_s
            if 0.1 < sw < 0.9:  # lifting off and landing aside, the foot is above everything under it
                assert p[2] > ground, f"foot {leg} at {t:.4f} s is {ground - p[2]:.3f} m inside the ground"
            goal = gait._goal[leg]
            assert goal[2] == pytest.approx(terrain.height(goal[0], goal[1]), abs=1e-12)
            assert terrain.edge_distance(goal[None, :2])[0] >= margin - 1e-9
            raised += gait._apex[leg] > gait.config.apex_m
    assert raised > 0  # some swings had to lift above the 0.1 m apex to clear a block
    assert gait.reference(12.0).foot_pos.shape == (4, 3)


def _min_clearance(terrain, p0, goal, apex, mode, radius, share=0.85):
    """The swing path's lowest height above the ground under the foot sphere's footprint where that ground rises
    above the swing's level path (the riser's edge), sampled every 0.1 % of the swing."""
    from controllers.gaits.trajectories import bump, swing_profile
    from controllers.gaits.trot_terrain import POKE_M

    ring = radius * np.array([[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    out = np.inf
    for s in np.linspace(0.1, 0.9, 801):
        sh, _, _, sz, _, _ = swing_profile(s, 0.0, share, mode)
        xy = p0[:2] + sh * (goal[:2] - p0[:2])
        level = p0[2] + sz * (goal[2] - p0[2])
        ground = max(terrain.height(*(xy + r)) for r in ring)
        if ground > level + POKE_M:
            out = min(out, level + apex * bump(s)[0] - ground)
    return out


def test_a_trot_swing_on_a_flat_tread_keeps_the_configured_apex_and_one_over_a_riser_clears_its_edge(robot):
    from controllers.gaits.trot_terrain import CLEARANCE_M, clearing_apex, level_mode

    r = robot.foot_radius
    terrain = stairs(0.15, 0.3, 6, "up", start_x_m=1.0)
    for x0, x1 in ((0.2, 0.45), (1.05, 1.25), (1.35, 1.55)):  # on the floor, on the first and the second tread
        # the lift-off contact point stands 7 mm inside the ground (touchdown depth and penetration)
        p0 = np.array([x0, 0.1, terrain.height(x0, 0.1) - 0.007])
        goal = np.array([x1, 0.1, terrain.height(x1, 0.1)])
        assert clearing_apex(terrain, p0, goal, 0.85, level_mode(goal[2] - p0[2]), 0.1, r) == 0.1
    # from 10 cm before the riser onto the first tread: the riser is crossed early in the swing
    p0, goal = np.array([0.9, 0.1, -0.007]), np.array([1.2, 0.1, 0.15])
    mode = level_mode(goal[2] - p0[2])
    apex = clearing_apex(terrain, p0, goal, 0.85, mode, 0.1, r)
    assert 0.1 < apex < 0.2
    # the apex is checked every 1 % of the swing: between two checks the edge may come up to 1 cm closer
    assert _min_clearance(terrain, p0, goal, apex, mode, r) > CLEARANCE_M - 0.01
    assert _min_clearance(terrain, p0, goal, 0.1, mode, r) < 0.02  # the plain apex would graze the riser's edge


def test_the_trot_on_stairs_raises_and_pitches_its_torso_with_the_footholds_and_plans_on_a_plane_otherwise(robot):
    from controllers.terrain import plane

    terrain = stairs(0.1, 0.3, 6, "up", start_x_m=1.0)
    gait = _trot(robot, terrain, 0.3)
    refs = [gait.reference(t) for t in np.arange(0.0, 9.0, 0.0025)]
    z = np.array([r.torso_pos[2] for r in refs])
    x = np.array([r.torso_pos[0] for r in refs])
    assert z[0] == pytest.approx(robot.spec.standing_height_m, abs=1e-3)
    on_flight = (x > 1.6) & (x < 2.2)
    assert np.all(z[on_flight] > robot.spec.standing_height_m + 0.05)  # the torso climbs with the treads
    pitch = np.array([np.arctan2(-r.torso_rot[2, 0], r.torso_rot[0, 0]) for r in refs])
    assert pitch[on_flight].mean() < -0.1  # nose up on the flight
    assert not _trot(robot, plane(), 0.3).terrain_aware


def test_a_trot_swings_foothold_stays_on_the_tread_it_chose_at_lift_off_while_the_velocity_wobbles(robot, monkeypatch):
    """The Raibert foothold follows the measured velocity, so it drifts during a swing. On 15 cm stairs a drift across
    a riser used to move the goal to the other tread mid-swing (seed 0 up: at 46 % of the swing, 15 cm down, onto the
    nosing). Here the measured velocity wobbles by 0.3 m/s: planned points do cross risers, and no goal changes level."""
    import controllers.gaits.trot as trot_module

    calls = []
    planned = trot_module.foothold_on

    def recorded(terrain, xy, margin_m, level_m=None):
        out = planned(terrain, xy, margin_m, level_m)
        calls.append((terrain.height(*xy), level_m, out[2]))
        return out

    monkeypatch.setattr(trot_module, "foothold_on", recorded)
    terrain = stairs(0.15, 0.3, 6, "up", start_x_m=1.0)
    gait = _trot(robot, terrain, 0.3)
    rng = np.random.default_rng(0)
    q = np.array(robot.nominal_q)
    first_goal = {}
    changed = 0
    for t in np.arange(0.0, 8.0, 0.0025):
        q[:3] = gait._pos
        v = np.zeros(18)
        v[:2] = [0.3 + rng.normal(0.0, 0.3), rng.normal(0.0, 0.1)]
        gait.reference(t, RobotState(q=q.copy(), v=v, t=t))
        for leg in range(4):
            if not gait._swinging[leg]:
                first_goal.pop(leg, None)
                continue
            z = first_goal.setdefault(leg, gait._goal[leg][2])
            changed += abs(gait._goal[leg][2] - z) > 1e-9
    crossed = [c for c in calls if c[1] is not None and abs(c[0] - c[1]) > 1e-3]
    assert len(crossed) > 0  # the wobble did carry planned points onto another tread
    bad = [c for c in calls if c[1] is not None and abs(c[2] - c[1]) > 1e-9]
    assert not bad
    assert changed == 0


def test_a_foothold_near_an_edge_moves_to_the_nearest_safe_spot_on_its_own_level():
    terrain = stairs(0.1, 0.3, 6, "up", start_x_m=1.0)
    moved = safe_foothold_of(terrain, np.array([0.98, 0.1]), 0.05)
    assert moved[0] == pytest.approx(0.95, abs=0.006) and moved[1] == pytest.approx(0.1, abs=1e-9)  # back, same tread
    assert np.array_equal(safe_foothold_of(terrain, np.array([0.8, 0.1]), 0.05), [0.8, 0.1])
    b = blocks(0.05, 0.3, 0.3, seed=1)
    c = b.centres_m[0]
    p = safe_foothold_of(b, c + [0.14, 0.0], 0.05)
    assert b.edge_distance(p[None, :])[0] >= 0.05 - 1e-9 and b.height(*p) == pytest.approx(0.05)


def test_swing_collisions_count_contacts_in_the_middle_of_a_swing_only():
    stance = np.ones((100, 4), dtype=bool)
    stance[10:30, 0] = False  # one swing of 20 ticks of leg 0
    contacts = np.zeros((100, 4), dtype=bool)
    contacts[10, 0] = contacts[29, 0] = True  # lifting off, landing: not collisions
    assert swing_collisions(stance, contacts) == 0
    contacts[18, 0] = True
    assert swing_collisions(stance, contacts) == 1
    contacts[50, 1] = True  # a stance leg's contact is no swing collision
    assert swing_collisions(stance, contacts) == 1


def test_the_terrain_experiment_writes_every_run_with_the_issue_keys(tmp_path):
    from quad_env.eval.cli import main as quad_eval

    assert quad_eval(["--experiment", "terrain", "--duration", "1.5", "--jobs", "2", "--no-progress",
                      "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "terrain.json").read_text())
    keys = {"name", "terrain", "gait", "command_vx_mps", "duration_s", "fell", "fall_time_s", "distance_m",
            "progress_ratio", "max_stance_slip_speed_mps", "foothold_edge_distance_min_m", "swing_collisions",
            "qp_failures"}
    assert len(result["runs"]) == 24 and all(keys <= set(r) for r in result["runs"])
    steep = [r for r in result["runs"] if r["terrain"]["kind"] == "stairs" and r["terrain"]["rise_m"] > 0.1
             and r["gait"] == "walk"]
    up = [r for r in steep if r["terrain"]["direction"] == "up"]
    down = [r for r in steep if r["terrain"]["direction"] == "down"]
    assert up and all(r["torso_height_m"] == 0.40 and r["command_vx_mps"] == 0.07 for r in up)
    assert len(down) == 4 and all(r["torso_height_m"] == 0.44 and r["command_vx_mps"] == 0.07 for r in down)
    assert {"max_rise_climbed_m", "max_rise_descended_m", "descent_scan_m"} <= set(result)
    assert result["descent_scan_m"] == [0.1, 0.13, 0.15, 0.17, 0.18]
    assert result["trot_rise_scan_m"] == [0.1, 0.12, 0.15] and set(result["max_rise_by_gait"]) == {"walk", "trot"}
    assert result["max_rise_by_gait"]["walk"] == {"up": result["max_rise_climbed_m"],
                                                  "down": result["max_rise_descended_m"]}
    assert (tmp_path / "terrain.png").exists()
    report = (tmp_path / "report.md").read_text()
    assert "terrain, walk stairs up 10cm" in report and "terrain, walk stairs down 17cm" in report
    assert "terrain, trot largest rise" in report


def test_the_largest_rise_held_stops_at_the_first_rise_that_fell():
    from quad_env.eval.experiments.terrain import largest_rise_held

    def row(rise, direction, fell, gait="walk"):
        return {"gait": gait, "fell": fell, "terrain": {"kind": "stairs", "rise_m": rise, "direction": direction}}

    runs = [row(0.1, "down", False), row(0.13, "down", False), row(0.15, "down", True), row(0.17, "down", False),
            row(0.15, "up", False), row(0.2, "down", True, gait="trot")]
    assert largest_rise_held(runs, "down") == (0.13, [0.1, 0.13, 0.15, 0.17])
    assert largest_rise_held(runs, "up") == (0.15, [0.15])
    assert largest_rise_held([row(0.1, "down", True)], "down") == (None, [0.1])


@pytest.mark.slow
@pytest.mark.parametrize("direction", ["up", "down"])
def test_the_static_walk_climbs_and_descends_six_10_cm_stairs_without_a_fall_or_a_swing_collision(direction):
    from quad_env.eval.experiments.common import Settings

    _, m = TerrainJob(Settings(progress=False), direction, {**STAIRS, "rise_m": 0.1, "direction": direction}, "walk",
                      0.1, 30.0)()
    assert not m["fell"] and m["progress_ratio"] >= 0.9
    assert m["swing_collisions"] == 0 and m["foothold_edge_distance_min_m"] >= TERRAIN_EDGE_MARGIN_M


@pytest.mark.slow
def test_the_static_walk_climbs_six_15_cm_stairs_lower_and_slower_without_a_fall():
    """The anchor of the terrain issue: legged_gym trains risers up to 21 cm. 15 × 30 cm stairs are a 27° flight; the
    walk climbs all six with its torso 0.40 m above its footholds at 0.07 m/s (at 0.48 m and 0.1 m/s it fell)."""
    from quad_env.eval.experiments.common import Settings
    from quad_env.eval.experiments.terrain import STEEP_STAIRS_HEIGHT_M, STEEP_STAIRS_S, STEEP_STAIRS_VX_MPS

    log, m = TerrainJob(Settings(progress=False), "up15", {**STAIRS, "rise_m": 0.15, "direction": "up"}, "walk",
                        STEEP_STAIRS_VX_MPS, STEEP_STAIRS_S, None, STEEP_STAIRS_HEIGHT_M)()
    assert not m["fell"] and m["progress_ratio"] >= 0.9
    assert log.base_pos[-1, 2] > 6 * 0.15 + 0.3  # on top of the sixth step
    assert m["foothold_edge_distance_min_m"] >= TERRAIN_EDGE_MARGIN_M


@pytest.mark.slow
def test_the_static_walk_descends_six_15_cm_stairs_with_its_torso_at_0_44_m_without_a_fall():
    """The off-the-flat issue asks the walk down 17 cm (it climbs 17). Down 15 cm held on reset seeds 0-7, 17 cm on 6
    of them (docs/results.md); this is seed 8, which no choice of the descent's height saw."""
    from quad_env.eval.experiments.common import Settings
    from quad_env.eval.experiments.terrain import STEEP_DESCENT_HEIGHT_M, STEEP_STAIRS_S, STEEP_STAIRS_VX_MPS

    log, m = TerrainJob(Settings(seed=8, progress=False), "down15", {**STAIRS, "rise_m": 0.15, "direction": "down"},
                        "walk", STEEP_STAIRS_VX_MPS, STEEP_STAIRS_S, None, STEEP_DESCENT_HEIGHT_M)()
    assert not m["fell"] and m["progress_ratio"] >= 0.9
    assert log.base_pos[-1, 2] < 0.6  # on the floor below the sixth step


@pytest.mark.slow
@pytest.mark.parametrize("terrain, gait, vx, duration", [({"kind": "heightfield", "amplitude_m": 0.03}, "walk", 0.1, 30.0),
                                                         ({"kind": "heightfield", "amplitude_m": 0.03}, "trot", 0.5, 20.0),
                                                         ({"kind": "blocks", "height_m": 0.05}, "trot", 0.4, 20.0)])
def test_rough_ground_and_blocks_are_crossed_without_a_fall(terrain, gait, vx, duration):
    from quad_env.eval.experiments.common import Settings

    log, m = TerrainJob(Settings(progress=False), "rough", terrain, gait, vx, duration)()
    assert not m["fell"] and m["progress_ratio"] >= 0.8
    # Nothing touches the terrain in the middle of a swing. The trot's 10-cm swings graze the ground in their first
    # and last tenth-to-fifth (lift-off from a contact point 7 mm inside the ground, landing on a slope of the rough
    # ground): 22 and 33 of terrain.json's 10-90 % count, none in 20-80 % (measured; the blind trot's were 55 and 104).
    assert swing_collisions(log.stance, log.leg_contacts, window=(0.2, 0.8)) == 0


@pytest.mark.slow
@pytest.mark.parametrize("direction, at_least", [("up", 9), ("down", 9)])
def test_the_trot_goes_up_and_down_six_10_cm_stairs_at_0_3_mps_on_most_unseen_reset_seeds(direction, at_least):
    """Measured on reset seeds 0-39 (docs/results.md): up 40 of 40 without a fall, down 40 of 40, since the swing's
    tread is latched and the torso keeps the feet in reach (before: up 33 of 40, and the bound here was 6). These are
    seeds 40-49, which no choice of the gait's constants saw; the bounds were set from those rates before these ran."""
    from quad_env.eval.experiments.common import Settings
    from quad_env.eval.experiments.terrain import TROT_STAIRS_VX_MPS

    held = 0
    for seed in range(40, 50):
        _, m = TerrainJob(Settings(seed=seed, progress=False), direction, {**STAIRS, "rise_m": 0.1,
                          "direction": direction}, "trot", TROT_STAIRS_VX_MPS, 20.0)()
        held += not m["fell"] and m["progress_ratio"] >= 0.8
    assert held >= at_least


@pytest.mark.slow
def test_the_static_walk_goes_up_over_a_platform_and_down_a_composite_course():
    from quad_env.eval.experiments.common import Settings
    from quad_env.eval.experiments.terrain import COURSE

    _, m = TerrainJob(Settings(progress=False), "course", COURSE, "walk", 0.1, 40.0)()
    assert not m["fell"] and m["progress_ratio"] >= 0.9
    assert m["swing_collisions"] == 0 and m["foothold_edge_distance_min_m"] >= TERRAIN_EDGE_MARGIN_M


def test_stance_slip_counts_from_20_ms_into_a_stance_and_after_the_resets_settling():
    from quad_env.metrics import settled_stance_slip_speeds

    dt = 0.0025
    t = np.arange(400) * dt
    stance = np.ones((400, 4), dtype=bool)
    stance[200:240, 0] = False  # leg 0 swings, lands at tick 240
    vel = np.zeros((400, 4, 3))
    vel[:100, 1, 0] = 5.0  # before 0.25 s: the reset's settling
    vel[240:247, 0, 0] = 3.0  # the first 17.5 ms of leg 0's new stance: the touchdown
    normals = np.tile([0.0, 0.0, 1.0], (400, 4, 1))
    assert settled_stance_slip_speeds(t, vel, stance, normals, dt).max() == 0.0
    vel[260, 0, 1] = 0.2  # 50 ms into the stance: slip
    assert settled_stance_slip_speeds(t, vel, stance, normals, dt).max() == pytest.approx(0.2)
