"""A straight flight of stairs along +x: flat floor, ``n_steps`` risers of ``rise_m`` a ``tread_m`` apart, a landing.

Going ``up``, the floor is at z = 0 before the first riser (at ``start_x_m``), each riser lifts the ground by
``rise_m`` and the top landing (at ``n_steps · rise_m``) runs to the end of the extent. Going ``down``, the robot
starts on a platform ``n_steps · rise_m`` high and each riser lowers the ground to the floor at z = 0. The flight
spans ``|y| ≤ half_width_m``; beside it the floor is at z = 0 (the boxes have sides). The height is
right-continuous in x: a riser's own x belongs to the tread after it. Treads are level: the normal is up.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from controllers.terrain.base import TerrainGeom
from controllers.terrain.graph import GraphTerrain, up_normals

FLOOR = "floor"
DIRECTIONS = ("up", "down")


@dataclass(frozen=True)
class Stairs(GraphTerrain):
    """See the module docstring. Lengths in metres.

    Attributes:
        rise_m: riser height, in (0, 0.3] m.
        tread_m: run of one step (riser to riser), in [0.15, 1] m.
        n_steps: number of risers, ≥ 1.
        direction: ``"up"`` or ``"down"`` (walking towards +x).
        start_x_m: x of the first riser [m] (the robot starts at x = 0 on the floor or the platform).
        half_width_m: half the flight's width along y [m].
        half_extent_m: queries are answered for |x|, |y| within this [m].
    """

    rise_m: float = 0.1
    tread_m: float = 0.3
    n_steps: int = 6
    direction: str = "up"
    start_x_m: float = 1.0
    half_width_m: float = 1.5
    half_extent_m: float = 50.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rise_m) and 0.0 < self.rise_m <= 0.3):
            raise ValueError(f"stairs rise_m must be in (0, 0.3] m, got {self.rise_m!r}")
        if not (math.isfinite(self.tread_m) and 0.15 <= self.tread_m <= 1.0):
            raise ValueError(f"stairs tread_m must be in [0.15, 1] m, got {self.tread_m!r}")
        if not (isinstance(self.n_steps, (int, np.integer)) and self.n_steps >= 1):
            raise ValueError(f"stairs n_steps must be an integer >= 1, got {self.n_steps!r}")
        if self.direction not in DIRECTIONS:
            raise ValueError(f"stairs direction must be one of {DIRECTIONS}, got {self.direction!r}")
        if not (math.isfinite(self.start_x_m) and 0.3 <= self.start_x_m):
            raise ValueError(f"stairs start_x_m must be >= 0.3 m (the robot stands at x = 0), got {self.start_x_m}")
        if not (math.isfinite(self.half_width_m) and self.half_width_m >= 0.5):
            raise ValueError(f"stairs half_width_m must be >= 0.5 m, got {self.half_width_m}")
        end = self.start_x_m + self.n_steps * self.tread_m
        if not (math.isfinite(self.half_extent_m) and self.half_extent_m > end + 0.5):
            raise ValueError(f"stairs half_extent_m must exceed the flight's end x {end:g} m + 0.5 m, got "
                             f"{self.half_extent_m}")
        object.__setattr__(self, "n_steps", int(self.n_steps))

    name = "stairs"

    @property
    def extent_m(self) -> tuple[tuple[float, float], tuple[float, float]]:
        r = self.half_extent_m
        return ((-r, r), (-r, r))

    @functools.cached_property
    def riser_x_m(self) -> np.ndarray:
        """x of each riser [m] (n_steps; read-only, computed once)."""
        x = self.start_x_m + self.tread_m * np.arange(self.n_steps)
        x.setflags(write=False)
        return x

    def level(self, k: np.ndarray) -> np.ndarray:
        """Ground height after ``k`` risers (0 … n_steps) [m]."""
        k = np.asarray(k)
        return self.rise_m * (k if self.direction == "up" else self.n_steps - k)

    def _heights_normals(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = _stairs_heights(self.riser_x_m, self.rise_m, self.direction == "up", self.half_width_m, xy)
        return h, up_normals(len(h))

    def geoms(self) -> tuple[TerrainGeom, ...]:
        """The floor plane and one box per raised level (from z = 0 up to its tread)."""
        geoms = [TerrainGeom(name=FLOOR, kind="plane", pos=(0.0, 0.0, 0.0), quat_wxyz=(1.0, 0.0, 0.0, 0.0),
                             size=(0.0, 0.0, 0.05))]
        edges = np.r_[-self.half_extent_m, self.riser_x_m, self.half_extent_m]  # level k spans edges[k] … edges[k+1]
        for k in range(self.n_steps + 1):
            top = float(self.level(k))
            if top <= 0.0:
                continue
            x0, x1 = float(edges[k]), float(edges[k + 1])
            geoms.append(TerrainGeom(name=f"stairs_{k}", kind="box", pos=(0.5 * (x0 + x1), 0.0, 0.5 * top),
                                     quat_wxyz=(1.0, 0.0, 0.0, 0.0), size=(0.5 * (x1 - x0), self.half_width_m, 0.5 * top)))
        return tuple(geoms)

    def edge_distance(self, xy: np.ndarray) -> np.ndarray:
        """Distance along x from each point to the nearest riser edge [m] (a foothold's margin from an edge)."""
        return _riser_distances(self.riser_x_m, self._checked(xy))


@njit(cache=True)
def _stairs_heights(risers: np.ndarray, rise_m: float, up: bool, half_width_m: float, xy: np.ndarray) -> np.ndarray:
    """The ground height at each row of ``xy`` (N×2) [m]: ``rise_m`` times the risers at or behind its x (up) or
    ahead of it (down), 0 beside the flight (|y| > ``half_width_m``). ``risers``: their x, ascending [m]."""
    n = risers.shape[0]
    h = np.empty(xy.shape[0])
    for i in range(xy.shape[0]):
        if abs(xy[i, 1]) > half_width_m:
            h[i] = 0.0
            continue
        passed = 0  # risers at or behind x (the height is right-continuous: a riser's own x is on its tread)
        while passed < n and risers[passed] <= xy[i, 0]:
            passed += 1
        h[i] = rise_m * (passed if up else n - passed)
    return h


@njit(cache=True)
def _riser_distances(risers: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """|x − the nearest riser's x| for each row of ``xy`` [m]."""
    out = np.empty(xy.shape[0])
    for i in range(xy.shape[0]):
        best = np.inf
        for r in risers:
            best = min(best, abs(xy[i, 0] - r))
        out[i] = best
    return out


def stairs(rise_m: float = 0.1, tread_m: float = 0.3, n_steps: int = 6, direction: str = "up", **more) -> Stairs:
    """A flight of stairs; see :class:`Stairs` (``more``: its other fields)."""
    return Stairs(rise_m=rise_m, tread_m=tread_m, n_steps=n_steps, direction=direction, **more)
