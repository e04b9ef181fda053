"""What the trot plans on terrain (stairs, blocks, height fields): footholds on the surface away from edges, the
swing's level change and the apex that clears the ground under its path, and the torso's level and pitch from the
support. Pure functions of a :class:`~controllers.terrain.Terrain` and world points (metres, radians).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from controllers.gaits.geometry import rot_z
from controllers.gaits.trajectories import Z_EARLY, Z_LATE, Z_LINEAR, bump, swing_profile
from controllers.terrain.edges import safe_foothold

LEVEL_STEP_M = 0.02
"""A foothold this much above (below) its lift-off [m] is a step up (down): the swing reaches the new level in its
first (last) half instead of along the horizontal blend."""
CLEARANCE_M = 0.04
"""The swing foot's contact point stays this far above the ground along its path [m]."""
POKE_M = 0.015
"""The clearance is enforced only where the ground under the path rises more than this above the swing's level path
(lift-off to foothold) [m]: a riser, a block, a bump in between. Elsewhere the bump's own apex clears it. The level
path starts at the lift-off contact point, which stands 5-8 mm inside the ground (touchdown depth, penetration). It
used to be enforced everywhere: near lift-off and touchdown, where the bump is small, 4 cm of clearance asked for
more than the 0.2 m bound. So every swing on stairs, blocks and height fields rose 0.2 m, even on a flat tread. Those
fast, high swings jolted the stance pair with up to 2.3x the weight at each lift-off. The trot fell on 10 cm stairs
(seed 0 up at 7.7 s, down at 5.4 s; measured)."""
MAX_APEX_M = 0.2
"""The raised apex's bound [m] (the leg's reach)."""
SAMPLES = np.linspace(0.05, 0.95, 91)
"""Swing phases at which the path's clearance is checked: every 1 % of the swing. At every 5 % a step up of 15 cm
whose riser the foot crossed between two samples passed 1.2 cm inside the riser's edge (its reference)."""


def foothold_on(terrain, xy: np.ndarray, margin_m: float) -> np.ndarray:
    """The foothold (world, 3) [m] for the planned ``xy`` (2): moved to the nearest point at least ``margin_m``
    from an edge (same level first, see :func:`~controllers.terrain.edges.safe_foothold`), on the surface."""
    p = safe_foothold(terrain, xy, margin_m)
    return np.array([p[0], p[1], terrain.height(float(p[0]), float(p[1]))])


def level_mode(rise_m: float) -> int:
    """How the swing's level changes for a foothold ``rise_m`` above its lift-off [m]: early up, late down."""
    return Z_EARLY if rise_m > LEVEL_STEP_M else Z_LATE if rise_m < -LEVEL_STEP_M else Z_LINEAR


def clearing_apex(terrain, p0: np.ndarray, goal: np.ndarray, horizontal_share: float, mode: int, apex_m: float,
                  foot_radius_m: float) -> float:
    """The apex [m] of the swing's bump (64 s³(1 − s)³ along z) from ``p0`` to ``goal`` (world contact points, 3):
    at least ``apex_m``, and enough that the foot sphere's lowest point keeps :data:`CLEARANCE_M` above the ground
    at the sampled phases where that ground rises more than :data:`POKE_M` above the level path (the ground under the
    sphere's footprint: its centre and 4 points at its radius), at most :data:`MAX_APEX_M`."""
    sh, sz, lift = _profile_samples(float(horizontal_share), int(mode))
    d = goal - p0
    xy = p0[:2] + sh[:, None] * d[None, :2]
    level = p0[2] + sz * d[2]
    ring = foot_radius_m * RING
    ground = terrain.heights_and_normals((xy[:, None, :] + ring[None, :, :]).reshape(-1, 2))[0]
    ground = ground.reshape(len(SAMPLES), len(ring)).max(axis=1)
    short = (lift > 0.05) & (ground > level + POKE_M) & (ground + CLEARANCE_M > level + apex_m * lift)
    need = np.max((ground[short] + CLEARANCE_M - level[short]) / lift[short]) if short.any() else apex_m
    return float(min(max(need, apex_m), MAX_APEX_M))


RING = np.array([[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
"""The foot sphere's footprint as sampled under the path: its centre and four points at its radius (unit)."""


@functools.lru_cache(maxsize=16)
def _profile_samples(horizontal_share: float, mode: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The horizontal blend, the level blend and the bump at :data:`SAMPLES` (read-only arrays)."""
    rows = np.array([(*swing_profile(s, 0.0, horizontal_share, mode)[0:4:3], bump(s)[0]) for s in SAMPLES])
    rows.setflags(write=False)
    return rows[:, 0], rows[:, 1], rows[:, 2]


def support_level_and_pitch(points: np.ndarray, yaw: float) -> tuple[float, float]:
    """The mean height of the four support points (LF, LH, RF, RH: stance feet and swing footholds, world) [m] and
    the pitch [rad] of the line from the hind pair's mean to the front pair's along the heading ``yaw`` (about the
    heading's y axis: nose up is negative)."""
    front = points[[0, 2]].mean(axis=0)
    hind = points[[1, 3]].mean(axis=0)
    d = rot_z(yaw).T @ (front - hind)
    return float(points[:, 2].mean()), -math.atan2(d[2], max(d[0], 1e-3))


def rot_y(angle: float) -> np.ndarray:
    """Rotation by ``angle`` [rad] about y."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
