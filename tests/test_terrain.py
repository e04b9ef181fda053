"""The terrain the controller is told is the terrain MuJoCo simulates: heights and normals of the Terrain
protocol against MuJoCo ray casts on the geoms it builds; bad queries name the value and the extent."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from controllers.terrain import Terrain, TerrainQueryError, plane
from quad_env.scene import ScenarioConfig, add_terrain_geom


def _world_of(terrain) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec()
    for geom in terrain.geoms():
        add_terrain_geom(spec.worldbody, geom, 1.0)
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
        assert isinstance(sc.terrain, Terrain)
        np.testing.assert_array_equal(sc.terrain.normal(0.3, -0.2), sc.ground_normal)
        assert sc.terrain.height(0.0, 0.0) == 0.0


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
