"""Ground-plane geometry the gaits share: the terrain frame, foot contact points, the footprint, support triangles.

Every function is pure over its arguments (a :class:`~controllers.dynamics.model.RobotModel`'s scratch data aside).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pinocchio as pin
from numba import njit

from controllers.dynamics.model import RobotModel
from controllers.robots.legs import LEGS
from controllers.terrain import Terrain

TERRAIN_EDGE_MARGIN_M = 0.04
"""On terrain, a foot sphere's surface stays at least this far from a step's or block's edge [m]: its contact point
lies this plus the sphere's radius from the edge."""


class _HasHeight(Protocol):
    height_m: float | None


def standing_height(config: _HasHeight, robot: RobotModel) -> float:
    """The gait's base height above flat ground [m]: the config's, or the robot's standing height."""
    return robot.spec.standing_height_m if config.height_m is None else config.height_m


def height_along_normal(height_m: float, normal: np.ndarray) -> float:
    """Base height along the ground normal for a flat-ground ``height_m`` [m]: height_m·cos θ on a slope
    of θ, which keeps the legs' length when they stand along gravity."""
    return height_m * float(normal[2])


def terrain_rotation(normal: np.ndarray) -> np.ndarray:
    """Rotation whose z axis is ``normal`` and whose x axis is world x tilted into the plane."""
    n = normal / np.linalg.norm(normal)
    x = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - n[1] * n
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(n, x), n])


def foot_contact_points(robot: RobotModel, q: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Contact point (sphere bottom along ``normal``) of each foot at configuration q (4×3) [m]."""
    model, data = robot.model, robot.scratch_data
    pin.forwardKinematics(model, data, q)
    # Only the four foot frames (the same product oMi[parent]·placement as framesForwardKinematics, bit for bit):
    # 8 µs instead of 21 for all 51 frames and their Python-side reads.
    points = np.empty((len(LEGS), 3))
    for i, leg in enumerate(LEGS):
        points[i] = pin.updateFramePlacement(model, data, robot.foot_center_frame_ids[leg]).translation
    points -= robot.foot_radius * normal
    return points


def ground_plane_of(terrain: Terrain | None, normal, ground_point) -> tuple[np.ndarray, np.ndarray | None]:
    """The plane a gait plans on: the terrain's tangent plane under the world origin (where the envs reset
    the robot) when a ``terrain`` is given (exact for a :func:`controllers.terrain.plane`), else ``normal``
    and ``ground_point``. Returns (unit normal, point or None)."""
    if terrain is None:
        return np.asarray(normal, dtype=float) / np.linalg.norm(normal), _ground_point(ground_point)
    points, normals = terrain.local_planes(np.zeros((1, 2)))
    n = np.array(normals[0], dtype=float)
    return n / np.linalg.norm(n), np.array(points[0], dtype=float)


def _ground_point(ground_point) -> np.ndarray | None:
    """``ground_point`` as a finite 3-vector [m] (or None); a clear error otherwise."""
    if ground_point is None:
        return None
    try:
        p = np.asarray(ground_point, dtype=float)
    except (TypeError, ValueError):
        p = np.full(0, np.nan)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"ground_point must be a finite 3-vector (a point of the ground plane, world, m), got {ground_point!r}")
    return p


def footprint_origin(feet_w: np.ndarray, normal: np.ndarray, ground_point: np.ndarray | None) -> np.ndarray:
    """The terrain frame's origin (world) [m]: the mean of the feet's contact points, moved along the
    normal onto the ground plane through ``ground_point`` when it is given.

    Without ``ground_point`` the plane is the one through the initial footprint, whose height is the
    feet's at reset: a few millimetres off the ground (their clearance, and the reset's joint noise,
    −1.7 … +2.0 mm over seeds 0–5 in the envs). Footholds that high above the floor are reached after
    the planned touchdown (the swing's last millimetres take tens of milliseconds), so the gait would
    call an airborne foot a stance foot.
    """
    centre = feet_w.mean(axis=0)
    if ground_point is None:
        return centre
    return centre - normal * (normal @ (centre - np.asarray(ground_point, dtype=float)))


def project_into_triangle(point: np.ndarray, tri: np.ndarray, margin: float) -> np.ndarray:
    """Closest point to ``point`` (2-D) inside triangle ``tri`` (3×2) shrunk by ``margin`` [m]."""
    centroid = tri.mean(axis=0)
    normals, offsets = [], []
    for i in range(3):
        a, b = tri[i], tri[(i + 1) % 3]
        edge = b - a
        n = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
        if n @ (centroid - a) < 0:
            n = -n
        normals.append(n)
        offsets.append(n @ a + margin)
    N, d = np.array(normals), np.array(offsets)
    if np.all(N @ point >= d - 1e-12):
        return point.copy()
    candidates = []
    for i in range(3):
        p = point + (d[i] - N[i] @ point) * N[i]
        candidates.append(p)
        j = (i + 1) % 3
        try:
            candidates.append(np.linalg.solve(np.array([N[i], N[j]]), np.array([d[i], d[j]])))
        except np.linalg.LinAlgError:
            pass
    feasible = [c for c in candidates if np.all(N @ c >= d - 1e-9)]
    if not feasible:  # margin larger than the triangle's inradius: use its incentre-ish centroid
        return centroid
    return min(feasible, key=lambda c: float(np.linalg.norm(c - point)))


@njit(cache=True)
def rot_z(yaw):
    """Rotation about the z axis by ``yaw`` [rad]."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
