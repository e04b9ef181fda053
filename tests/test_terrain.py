"""The terrain the controller is told is the terrain MuJoCo simulates: heights and normals of the Terrain
protocol against MuJoCo ray casts on the geoms it builds; bad queries name the value and the extent."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from controllers.terrain import Terrain, TerrainQueryError, plane
from quad_env.sim.scene import ScenarioConfig, add_terrain_geom


def _world_of(terrain) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec()
    for geom in terrain.geoms():
        add_terrain_geom(spec, geom, 1.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _ray_down(model, data, x, y, z0=50.0) -> tuple[float, np.ndarray]:
    """Height of the first terrain surface below (x, y, z0) and the surface normal there (finite differences
    of neighbouring rays)."""
    def hit(px, py):
        geomid = np.array([-1], dtype=np.int32)
        dist = mujoco.mj_ray(model, data, np.array([px, py, z0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid)
        assert geomid[0] >= 0, f"no terrain below ({px}, {py})"
        return z0 - dist
    z = hit(x, y)
    d = 1e-4
    gx = (hit(x + d, y) - hit(x - d, y)) / (2 * d)
    gy = (hit(x, y + d) - hit(x, y - d)) / (2 * d)
    n = np.array([-gx, -gy, 1.0])
    return z, n / np.linalg.norm(n)


PLANES = [
    plane(),
    plane((0.0, 0.0, 0.0), (-math.sin(math.radians(30)), 0.0, math.cos(math.radians(30)))),
    plane((1.5, -2.0, 0.3), (0.1, -0.2, 1.0)),  # through any point, tilted about both axes
]


@pytest.mark.parametrize("terrain", PLANES, ids=["flat", "slope30", "offset_tilted"])
def test_plane_heights_and_normals_match_mujoco_ray_casts(terrain):
    model, data = _world_of(terrain)
    rng = np.random.default_rng(0)
    xy = rng.uniform(-3.0, 3.0, (20, 2))
    heights, normals = terrain.heights_and_normals(xy)
    for (x, y), h, n in zip(xy, heights, normals, strict=True):
        z, n_mj = _ray_down(model, data, x, y)
        assert h == pytest.approx(z, abs=1e-9)
        assert terrain.height(x, y) == pytest.approx(z, abs=1e-9)
        np.testing.assert_allclose(n, n_mj, atol=1e-6)
        np.testing.assert_allclose(terrain.normal(x, y), n_mj, atol=1e-6)
    # height_above: distance along the normal, zero on the surface.
    on = np.c_[xy, heights]
    np.testing.assert_allclose(terrain.height_above(on), 0.0, atol=1e-12)
    np.testing.assert_allclose(terrain.height_above(on + 0.1 * normals), 0.1, atol=1e-12)


def test_the_scenarios_terrain_is_the_plane_the_scene_builds():
    for slope in (0.0, 20.0, 30.0):
        sc = ScenarioConfig(slope_deg=slope)
        assert isinstance(sc.ground, Terrain)
        np.testing.assert_array_equal(sc.ground.normal(0.3, -0.2), sc.ground_normal)
        assert sc.ground.height(0.0, 0.0) == 0.0


def test_a_terrain_query_outside_its_extent_names_the_point_and_the_extent():
    terrain = plane(half_extent_m=10.0)
    with pytest.raises(TerrainQueryError, match=r"\(x, y\) = \(12.0, 0.0\) m, outside its extent x in \[-10.0, 10.0\]"):
        terrain.height(12.0, 0.0)
    with pytest.raises(ValueError, match="outside its extent"):  # TerrainQueryError is a ValueError
        terrain.heights_and_normals(np.array([[0.0, 0.0], [0.0, -11.0]]))
    with pytest.raises(ValueError, match="outside its extent"):
        terrain.normal(float("nan"), 0.0)


@pytest.mark.parametrize("normal, message", [((0.0, 0.0, -1.0), "must point upwards"),
                                             ((0.0, 0.0, 0.0), "not all zero"),
                                             ((1.0, 0.0), "3 finite numbers")])
def test_a_malformed_plane_is_refused_naming_the_value(normal, message):
    with pytest.raises(ValueError, match=message):
        plane((0.0, 0.0, 0.0), normal)


def _away_from_edges(terrain, xy: np.ndarray, margin: float = 1e-3) -> np.ndarray:
    """The rows of ``xy`` at least ``margin`` from a step or block edge (where a ray's finite differences straddle)."""
    if hasattr(terrain, "parts"):  # a composite: away from its edges and from its height fields' creases
        xy = xy[terrain.edge_distance(xy) > margin]
        for part in terrain.parts:
            if hasattr(part.terrain, "grid_m"):
                (x0, x1), (y0, y1) = part.region_m
                inside = (xy[:, 0] >= x0) & (xy[:, 0] < x1) & (xy[:, 1] >= y0) & (xy[:, 1] < y1)
                kept = _away_from_edges(part.terrain, xy[inside], margin)
                xy = np.vstack((xy[~inside], kept))
        return xy
    if hasattr(terrain, "edge_distance"):
        return xy[terrain.edge_distance(xy) > margin]
    if hasattr(terrain, "grid_m"):  # a height field's creases: grid lines and each cell's diagonal
        (x0, _), (y0, _) = terrain.extent_m
        u = (xy[:, 0] - x0) / terrain.resolution_m
        v = (xy[:, 1] - y0) / terrain.resolution_m
        fu, fv = u - np.floor(u), v - np.floor(v)
        tol = margin / terrain.resolution_m
        keep = (np.minimum(fu, 1 - fu) > tol) & (np.minimum(fv, 1 - fv) > tol) & (np.abs(fu - fv) > tol)
        return xy[keep]
    return xy


@pytest.mark.parametrize("terrain", [
    pytest.param(lambda: __import__("controllers.terrain", fromlist=["x"]).stairs(0.1, 0.3, 6, "up"), id="stairs up"),
    pytest.param(lambda: __import__("controllers.terrain", fromlist=["x"]).stairs(0.15, 0.3, 4, "down"), id="stairs down"),
    pytest.param(lambda: __import__("controllers.terrain", fromlist=["x"]).blocks(0.05, 0.3, 0.3, seed=2), id="blocks"),
    pytest.param(lambda: __import__("controllers.terrain", fromlist=["x"]).heightfield(0.03, 1.0, seed=1), id="heightfield"),
    pytest.param(lambda: __import__("controllers.terrain", fromlist=["x"]).heightfield(0.08, 0.4, seed=4,
                                                                                      resolution_m=0.04), id="rough"),
    pytest.param(lambda: _course(), id="composite"),
])
def test_stairs_blocks_and_heightfields_match_mujoco_ray_casts(terrain):
    """Heights and normals the controller reads equal what MuJoCo's geoms present to a ray from above, at 300
    random points (stairs, blocks: away from their edges; a heightfield: anywhere, on MuJoCo's own triangles)."""
    terrain = terrain()
    assert isinstance(terrain, Terrain) and not terrain.constant_tangent_plane
    model, data = _world_of(terrain)
    rng = np.random.default_rng(0)
    (x0, x1), (y0, y1) = terrain.extent_m
    xy = rng.uniform((max(x0, -1.5) + 0.01, max(y0, -2.0) + 0.01), (min(x1, 4.0) - 0.01, min(y1, 2.0) - 0.01), (300, 2))
    xy = _away_from_edges(terrain, xy)
    assert len(xy) > 200
    h, n = terrain.heights_and_normals(xy)
    scale = max(1.0, float(np.ptp(h)))
    for (x, y), hi, ni in zip(xy, h, n, strict=True):
        z, normal = _ray_down(model, data, x, y)
        assert z == pytest.approx(hi, abs=2e-6 * scale), f"height at ({x:.4f}, {y:.4f})"
        np.testing.assert_allclose(ni, normal, atol=2e-3, err_msg=f"normal at ({x:.4f}, {y:.4f})")
    points, normals = terrain.local_planes(xy)
    np.testing.assert_allclose(points[:, 2], h)
    np.testing.assert_allclose(terrain.height_above(points + [0.0, 0.0, 0.1]), 0.1 * normals[:, 2], atol=1e-12)


def _course():
    """A composite: three 10 cm stairs up to a 30 cm platform, a height field laid on the floor beyond, and blocks
    beside the start."""
    from controllers.terrain import blocks, composite, heightfield, plane, stairs

    return composite(
        (stairs(0.1, 0.3, 3, "up", start_x_m=1.0), ((0.8, 1.9), (-1.0, 1.0))),
        (plane(point=(0.0, 0.0, 0.3)), ((1.9, 2.5), (-1.0, 1.0))),
        (heightfield(0.04, 0.8, seed=2, region_m=((2.5, 4.5), (-2.0, 2.0)), offset_m=0.04), None),
        (blocks(0.08, 0.25, 0.4, seed=1, region_m=((-1.5, 0.6), (1.0, 2.0))), ((-1.5, 0.6), (1.0, 2.0))))


def test_a_composite_is_each_part_inside_its_region_and_the_floor_outside():
    from controllers.terrain import describe, make_terrain

    course = _course()
    xy = np.array([[0.0, 0.0], [1.05, 0.0], [1.65, 0.5], [2.0, -0.9], [1.5, 1.2], [3.0, 0.0], [-1.0, -1.5]])
    h, n = course.heights_and_normals(xy)
    hf = course.parts[2].terrain
    np.testing.assert_allclose(h, [0.0, 0.1, 0.3, 0.3, 0.0, hf.height(3.0, 0.0), 0.0], atol=1e-12)
    assert hf.grid_m.min() >= 0.0 and hf.height(3.0, 0.0) != 0.0
    np.testing.assert_allclose(n[[0, 1, 2, 3, 4, 6]], np.tile([0.0, 0.0, 1.0], (6, 1)))
    # a region's side is an edge where the ground steps (the stairs' side at y = −1 m) and none where it goes on
    # level (x = 1.9 m: the stairs' top tread, then the platform at the same height); a riser inside is one
    np.testing.assert_allclose(course.edge_distance(np.array([[1.88, 0.0], [1.31, 0.0], [1.5, -0.97]])),
                               [0.28, 0.01, 0.03], atol=1e-9)
    names = [g.name for g in course.geoms()]
    assert names.count("floor") == 1 and "part2_heightfield" in names
    boxes = {g.name: g for g in course.geoms() if g.kind == "box"}
    top = boxes["part0_stairs_3"]  # the stairs' top landing, clipped at the region's end x = 1.9 m
    assert top.pos[0] + top.size[0] == pytest.approx(1.9) and top.size[1] == pytest.approx(1.0)
    again = make_terrain(json.loads(json.dumps(describe(course))))
    assert again == course
    np.testing.assert_array_equal(again.heights_and_normals(xy)[0], h)


@pytest.mark.parametrize("parts, message", [
    ([{"terrain": {"kind": "stairs"}}], "needs a region_m"),
    ([{"terrain": {"kind": "heightfield", "region_m": [[2, 4], [-1, 1]]}}], "dips to .* below the floor"),
    ([{"terrain": {"kind": "plane", "normal_w": [0.1, 0, 1]}, "region_m": [[1, 2], [-1, 1]]}], "must be level"),
    ([{"terrain": {"kind": "blocks"}, "region_m": [[2, 1], [-1, 1]]}], "non-empty box"),
    ([{"terrain": {"kind": "stairs"}, "region_m": [[1, 80], [-1, 1]]}], "beyond the composite"),
    ([{"terrain": {"kind": "heightfield", "offset_m": 0.03, "region_m": [[2, 4], [-1, 1]]},
       "region_m": [[2, 3], [-1, 1]]}], "must be its grid"),
    ([{"ground": {"kind": "stairs"}}], "composite part 0 must be"),
    ([], "non-empty list"),
])
def test_a_malformed_composite_is_refused_naming_the_part(parts, message):
    with pytest.raises(ValueError, match=message):
        ScenarioConfig(terrain={"kind": "composite", "parts": parts})


def test_stairs_rise_by_their_riser_and_a_heightfield_is_flat_where_the_robot_stands():
    from controllers.terrain import heightfield, stairs

    up = stairs(0.12, 0.3, 5, "up", start_x_m=1.0)
    x = np.array([0.0, 0.99, 1.0, 1.29, 1.3, 2.2, 5.0])
    np.testing.assert_allclose(up.heights_and_normals(np.c_[x, np.zeros_like(x)])[0],
                               [0, 0, 0.12, 0.12, 0.24, 0.6, 0.6], atol=1e-12)
    down = stairs(0.12, 0.3, 5, "down", start_x_m=1.0)
    np.testing.assert_allclose(down.heights_and_normals(np.c_[x, np.zeros_like(x)])[0],
                               [0.6, 0.6, 0.48, 0.48, 0.36, 0.0, 0.0], atol=1e-12)
    hf = heightfield(0.05, 1.0, seed=3)
    r = np.linspace(0, hf.flat_radius_m, 20)
    np.testing.assert_allclose(hf.heights_and_normals(np.c_[r, 0 * r])[0], 0.0, atol=1e-8)  # float32 samples
    assert np.max(np.abs(hf.grid_m)) == pytest.approx(0.05, rel=1e-6)


def test_a_terrain_given_as_a_dict_builds_the_same_terrain_and_gym_make_takes_it():
    import gymnasium as gym

    import quad_env  # noqa: F401
    from controllers.terrain import stairs

    sc = ScenarioConfig(terrain={"kind": "stairs", "rise_m": 0.1, "tread_m": 0.3, "n_steps": 6})
    assert sc.ground == stairs(0.1, 0.3, 6) and sc.ground is sc.terrain
    env = gym.make("quad_env/AnymalTorque-v0", scenario={"terrain": {"kind": "stairs", "rise_m": 0.1, "n_steps": 3,
                                                                     "direction": "down"}})
    obs, info = env.reset(seed=0)
    base = env.unwrapped.sim.data.qpos[:3]
    assert base[2] == pytest.approx(0.3 + 0.47, abs=0.05)  # stands on the 3 × 10 cm platform
    assert obs[0] == pytest.approx(base[2] - 0.3, abs=1e-6)  # base height above the ground under it
    env.close()


@pytest.mark.parametrize("spec, message", [
    ({"kind": "lava"}, "kind must be one of"),
    ({"kind": "stairs", "riser": 0.1}, "unknown stairs terrain fields"),
    ({"kind": "stairs", "rise_m": 0.5}, "rise_m must be in"),
    ({"kind": "blocks", "density": 0.0}, "density must be in"),
    ({"kind": "heightfield", "amplitude_m": -0.01}, "amplitude_m must be in"),
    ({"kind": "stairs", "rise_m": -0.1}, "rise_m must be in"),
    ({"kind": "stairs", "tread_m": 0.05}, "tread_m must be in"),
    ({"kind": "heightfield", "seed": 1.5}, "seed must be an integer"),
    ({"kind": "blocks", "seed": "7"}, "seed must be an integer"),
    ("stairs", "must be a controllers.terrain.Terrain or a dict"),
])
def test_a_malformed_terrain_is_refused_naming_the_value(spec, message):
    with pytest.raises(ValueError, match=message):
        ScenarioConfig(terrain=spec)


def test_a_height_field_steeper_than_the_controllers_friction_is_refused_before_a_run():
    from quad_env.eval.experiments.common import Settings, make_controller, make_env, make_gait
    from quad_env.loop import ControlLoop

    steep = ScenarioConfig(terrain={"kind": "heightfield", "amplitude_m": 0.08, "wavelength_m": 0.4})
    assert steep.ground.max_gradient > 0.5  # 43° at its steepest
    env = make_env(steep)
    with pytest.raises(ValueError, match=r"amplitude_m 0.08 m .* steeper than the controller's friction μ 0.5"):
        ControlLoop(env.unwrapped, make_controller(Settings(progress=False, controller_mu=0.5)), make_gait(Settings(), steep, "stand"))
    gentle = ScenarioConfig(terrain={"kind": "heightfield", "amplitude_m": 0.03})
    ControlLoop(make_env(gentle).unwrapped, make_controller(Settings(progress=False)), make_gait(Settings(), gentle, "stand"))


def test_a_slope_and_a_terrain_together_are_refused():
    with pytest.raises(ValueError, match="either slope_deg"):
        ScenarioConfig(slope_deg=10.0, terrain={"kind": "blocks"})


@pytest.mark.parametrize("spec", [{"kind": "stairs", "direction": "down", "n_steps": 4},
                                  {"kind": "heightfield", "amplitude_m": 0.05}, {"kind": "blocks", "density": 0.4}],
                         ids=["on a platform", "heightfield", "blocks"])
def test_the_robot_stands_where_the_reset_puts_it_on_every_terrain(spec):
    """The reset stands the robot on the terrain under the origin; standing 3 s there, it keeps its height and the
    feet carry its weight (Σ f_z = m g)."""
    from quad_env.eval.driver import run_controller
    from quad_env.eval.experiments.common import Settings, make_controller, make_env, make_gait

    scenario = ScenarioConfig(terrain=spec)
    env = make_env(scenario)
    log = run_controller(env, make_controller(Settings(progress=False)), make_gait(Settings(), scenario, "stand"), 3.0, 0, False)
    ground = scenario.ground.height(0.0, 0.0)
    assert not log.fell
    assert log.base_pos[-1, 2] - ground == pytest.approx(0.47, abs=0.02)
    weight = 30.475 * 9.81
    assert np.sum(log.contact_measured[-1][:, 2]) == pytest.approx(weight, rel=0.02)


def test_a_height_fields_one_call_tangent_planes_are_its_heights_and_normals_bit_for_bit():
    from controllers.terrain import heightfield

    t = heightfield(0.03, 1.0, 3)
    rng = np.random.default_rng(0)
    xy = np.column_stack([rng.uniform(-1.9, 13.9, 2000), rng.uniform(-2.9, 2.9, 2000)])
    points, normals = t.local_planes(xy)
    h, n = t.heights_and_normals(xy)
    assert np.array_equal(points[:, :2], xy) and np.array_equal(points[:, 2], h) and np.array_equal(normals, n)
    with pytest.raises(TerrainQueryError, match=r"\(x, y\) = \(nan, 0.0\)"):
        t.local_planes(np.array([[0.0, 0.0], [np.nan, 0.0]]))
