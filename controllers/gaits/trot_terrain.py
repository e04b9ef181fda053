"""What the trot plans on terrain (stairs, blocks, height fields): footholds on the surface away from edges, the
swing's level change and the apex that clears the ground under its path, and the torso's level and pitch from the
support. Pure functions of a :class:`~controllers.terrain.Terrain` and world points (metres, radians).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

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


def foothold_on(terrain, xy: np.ndarray, margin_m: float, level_m: float | None = None) -> np.ndarray:
    """The foothold (world, 3) [m] for the planned ``xy`` (2): moved to the nearest point at least ``margin_m``
    from an edge and on the level ``level_m`` [m] (None: the level of ``xy``; see
    :func:`~controllers.terrain.edges.safe_foothold`), on the surface."""
    p = safe_foothold(terrain, xy, margin_m, level_m)
    return np.array([p[0], p[1], terrain.heights_and_normals(p)[0][0]])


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
    probes = _footprint_probes(p0, goal, sh, foot_radius_m * RING)
    ground = terrain.heights_and_normals(probes)[0]
    return _clearing_need(ground, len(RING), p0[2], goal[2] - p0[2], sz, lift, apex_m)


@njit(cache=True)
def _footprint_probes(p0: np.ndarray, goal: np.ndarray, sh: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """The ground points (len(sh)·len(ring) × 2) [m] under the foot sphere's footprint ``ring`` (offsets, m) at the
    path's horizontal blend ``sh`` from ``p0`` to ``goal``: sample-major, ring-minor."""
    dx, dy = goal[0] - p0[0], goal[1] - p0[1]
    out = np.empty((sh.shape[0] * ring.shape[0], 2))
    for i in range(sh.shape[0]):
        x, y = p0[0] + sh[i] * dx, p0[1] + sh[i] * dy
        for k in range(ring.shape[0]):
            out[i * ring.shape[0] + k, 0] = x + ring[k, 0]
            out[i * ring.shape[0] + k, 1] = y + ring[k, 1]
    return out


@njit(cache=True)
def _clearing_need(ground: np.ndarray, per_sample: int, z0: float, rise: float, sz: np.ndarray, lift: np.ndarray,
                   apex_m: float) -> float:
    """:func:`clearing_apex`'s apex from the ground heights under each sample's footprint (``per_sample`` a sample,
    sample-major) [m]: the highest footprint point of each sample, the level path z0 + sz·rise, and the samples where
    the ground pokes above it (lift > 0.05, ground > level + POKE_M, and the bump of ``apex_m`` not clearing it)."""
    need = -np.inf
    for i in range(sz.shape[0]):
        g = ground[i * per_sample]
        for k in range(1, per_sample):
            g = max(g, ground[i * per_sample + k])
        level = z0 + sz[i] * rise
        if lift[i] > 0.05 and g > level + POKE_M and g + CLEARANCE_M > level + apex_m * lift[i]:
            need = max(need, (g + CLEARANCE_M - level) / lift[i])
    if need == -np.inf:
        need = apex_m
    return min(max(need, apex_m), MAX_APEX_M)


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
    heading's y axis: nose up is negative). NumPy's means, bit for bit: of a pair (a + b) / 2, of the four heights
    their sum in order over 4."""
    front = (points[0] + points[2]) / 2.0
    hind = (points[1] + points[3]) / 2.0
    d = rot_z(yaw).T @ (front - hind)
    z = points[:, 2]
    return float(z[0] + z[1] + z[2] + z[3]) / 4.0, -math.atan2(d[2], max(d[0], 1e-3))


def rot_y(angle: float) -> np.ndarray:
    """Rotation by ``angle`` [rad] about y."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
