"""A plane through any point with any upward normal: the flat floor and the slopes."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.terrain.base import TerrainGeom, check_in_extent, first_outside


@dataclass(frozen=True)
class Plane:
    """The plane ``n · (p − point) = 0``.

    Attributes:
        point: a point of the plane in world [m].
        normal_w: unit upward normal (normalised here; must have n_z > 0: the ground is a graph z(x, y)).
        half_extent_m: queries are answered within this distance of ``point`` along x and y [m] (the
            simulated plane itself is infinite).
    """

    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal_w: tuple[float, float, float] = (0.0, 0.0, 1.0)
    half_extent_m: float = 100.0
    _n: np.ndarray = field(init=False, repr=False, compare=False)
    _p: np.ndarray = field(init=False, repr=False, compare=False)
    _box: tuple[float, float, float, float] = field(init=False, repr=False, compare=False)
    _tiles: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = np.asarray(self.point, dtype=float).reshape(-1)
        n = np.asarray(self.normal_w, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ValueError(f"plane point must be 3 finite numbers [m], got {self.point!r}")
        if n.shape != (3,) or not np.isfinite(n).all() or np.linalg.norm(n) == 0:
            raise ValueError(f"plane normal must be 3 finite numbers, not all zero, got {self.normal_w!r}")
        norm = float(np.linalg.norm(n))
        if abs(norm - 1.0) > 1e-12:  # a unit normal is kept bit for bit
            n = n / norm
        if not n[2] > 1e-6:
            raise ValueError(f"plane normal must point upwards (n_z > 0), got {n.tolist()}")
        if not (math.isfinite(self.half_extent_m) and self.half_extent_m > 0):
            raise ValueError(f"plane half_extent_m must be a finite number > 0 m, got {self.half_extent_m}")
        n.setflags(write=False)
        p = p.copy()
        p.setflags(write=False)
        object.__setattr__(self, "_p", p)
        object.__setattr__(self, "_tiles", {})
        object.__setattr__(self, "_box", (p[0] - self.half_extent_m, p[0] + self.half_extent_m,
                                          p[1] - self.half_extent_m, p[1] + self.half_extent_m))
        object.__setattr__(self, "point", tuple(float(v) for v in p))
        object.__setattr__(self, "normal_w", tuple(float(v) for v in n))
        object.__setattr__(self, "_n", n)

    constant_tangent_plane = True
    """A plane's tangent plane is itself, everywhere."""

    @property
    def extent_m(self) -> tuple[tuple[float, float], tuple[float, float]]:
        px, py, _ = self.point
        r = self.half_extent_m
        return ((px - r, px + r), (py - r, py + r))

    def height(self, x: float, y: float) -> float:
        check_in_extent(self.extent_m, np.array([x, y]), "plane")
        px, py, pz = self.point
        nx, ny, nz = self.normal_w
        return pz - (nx * (x - px) + ny * (y - py)) / nz

    def normal(self, x: float, y: float) -> np.ndarray:
        check_in_extent(self.extent_m, np.array([x, y]), "plane")
        return self._n.copy()

    def heights_and_normals(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        check_in_extent(self.extent_m, xy, "plane")
        px, py, pz = self.point
        nx, ny, nz = self.normal_w
        return pz - (nx * (xy[:, 0] - px) + ny * (xy[:, 1] - py)) / nz, np.tile(self._n, (xy.shape[0], 1))

    def local_planes(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plane itself under every point: its ``point`` and normal, broadcast to N rows (read-only views)."""
        if first_outside(xy, *self._box) >= 0:
            check_in_extent(self.extent_m, xy, "plane")
        tiles = self._tiles.get(xy.shape[0])
        if tiles is None:
            tiles = (np.tile(self._p, (xy.shape[0], 1)), np.tile(self._n, (xy.shape[0], 1)))
            for a in tiles:
                a.setflags(write=False)
            self._tiles[xy.shape[0]] = tiles
        return tiles

    def height_above(self, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        check_in_extent(self.extent_m, points[:, :2], "plane")
        return (points - np.asarray(self.point)) @ self._n

    def geoms(self) -> tuple[TerrainGeom, ...]:
        """One MuJoCo plane through ``point`` whose z axis is the normal (rotation about the axis z × n)."""
        n = self._n
        c = float(n[2])
        axis = np.array([-n[1], n[0], 0.0])  # z × n
        s = float(np.linalg.norm(axis))
        if s < 1e-12:
            quat = (1.0, 0.0, 0.0, 0.0)
        else:
            angle = math.atan2(s, c)
            a = axis / s
            quat = (math.cos(angle / 2), *(float(v) * math.sin(angle / 2) for v in a))
        return (TerrainGeom(name="floor", kind="plane", pos=self.point, quat_wxyz=quat, size=(0.0, 0.0, 0.05)),)


def plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), half_extent_m: float = 100.0) -> Plane:
    """The plane through ``point`` [m] with upward ``normal``; see :class:`Plane`."""
    return Plane(point=tuple(np.asarray(point, dtype=float).reshape(-1)),
                 normal_w=tuple(np.asarray(normal, dtype=float).reshape(-1)), half_extent_m=half_extent_m)
