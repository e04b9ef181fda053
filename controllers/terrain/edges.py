"""Footholds away from edges: the nearest point at least a margin from any step or block edge."""

from __future__ import annotations

import numpy as np

RINGS_M = np.arange(0.005, 0.2001, 0.005)
"""Search radii around a foothold too close to an edge [m]."""
LEVEL_RINGS_M = np.arange(0.21, 0.6001, 0.01)
"""Further radii searched when a given level has no point within :data:`RINGS_M` [m]."""
ANGLES = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)


def safe_foothold(terrain, xy: np.ndarray, margin_m: float, level_m: float | None = None) -> np.ndarray:
    """``xy`` (2) [m] when the terrain has no edges there (no ``edge_distance``, or it is ≥ ``margin_m``) and, with
    ``level_m`` given, ``xy`` lies on that level; else the nearest point of rings around it (radii up to 0.2 m, 24
    directions) that is at least ``margin_m`` from every edge and on the level ``level_m`` [m] (None: the level of
    ``xy``; the same tread or block top: a moved foothold does not add a step). A given level is searched on out to
    0.6 m (:data:`LEVEL_RINGS_M`). Else the nearest such point on any level within 0.2 m, or ``xy`` itself when
    there is none."""
    xy = np.asarray(xy, dtype=float).reshape(2)
    distance = getattr(terrain, "edge_distance", None)
    if distance is None:
        return xy
    clear = distance(xy[None, :])[0] >= margin_m
    if level_m is None:
        if clear:
            return xy
        level = terrain.heights_and_normals(xy[None, :])[0][0]
    else:
        level = float(level_m)
        if clear and abs(terrain.heights_and_normals(xy[None, :])[0][0] - level) < 1e-3:
            return xy
    fallback = None
    for r in RINGS_M if level_m is None else np.concatenate([RINGS_M, LEVEL_RINGS_M]):
        candidates = xy + r * np.c_[np.cos(ANGLES), np.sin(ANGLES)]
        ok = distance(candidates) >= margin_m
        if not ok.any():
            continue
        same = ok & (np.abs(terrain.heights_and_normals(candidates)[0] - level) < 1e-3)
        if same.any():
            return candidates[np.flatnonzero(same)[0]]
        if fallback is None and r <= RINGS_M[-1]:  # any level counts within RINGS_M only
            fallback = candidates[np.flatnonzero(ok)[0]]
    return xy if fallback is None else fallback
