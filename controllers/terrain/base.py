"""The terrain protocol: what every consumer of the ground may ask of it (world frame, SI units)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numba import njit


class TerrainQueryError(ValueError):
    """A terrain was asked about a point outside its extent (a ``ValueError`` naming the point and the extent)."""


@dataclass(frozen=True)
class TerrainGeom:
    """One MuJoCo geom of the terrain, described without MuJoCo (the scene turns it into a geom).

    Attributes:
        name: geom name.
        kind: ``"plane"``, ``"box"`` or ``"hfield"``.
        pos: centre in world [m] (a height field's: its lowest sample's height); quat_wxyz: orientation (w, x, y, z).
        size: MuJoCo's size triple (plane: half-extents for rendering, 0 = infinite; box: half-sizes; height field:
            half-extents along x and y and the elevation range) [m].
        hfield: for a height field, (nrow, ncol, base thickness [m], samples nrow×ncol normalised to [0, 1],
            rows along y).
    """

    name: str
    kind: str
    pos: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float]
    size: tuple[float, float, float]
    hfield: Any = field(default=None, compare=False)


@runtime_checkable
class Terrain(Protocol):
    """The ground. Queries outside :attr:`extent_m` raise :class:`TerrainQueryError`.

    Attributes:
        extent_m: ((x_min, x_max), (y_min, y_max)) of the region the terrain describes [m].
        constant_tangent_plane: whether :meth:`local_planes` gives the same plane everywhere (a plane): the
            simulation then reads it once instead of at every control tick.
    """

    extent_m: tuple[tuple[float, float], tuple[float, float]]
    constant_tangent_plane: bool

    def height(self, x: float, y: float) -> float:
        """Ground height z at (x, y) [m]."""
        ...

    def normal(self, x: float, y: float) -> np.ndarray:
        """Unit upward normal of the ground at (x, y) (3)."""
        ...

    def heights_and_normals(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Heights (N) [m] and unit normals (N×3) at the rows of ``xy`` (N×2) [m], in one call."""
        ...

    def local_planes(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The ground's tangent plane under each row of ``xy`` (N×2) [m]: a point of the ground there (N×3)
        [m] and the unit normal (N×3). What the fall check, the slip metrics and the gaits read (read-only
        arrays; the hot path calls it every control tick)."""
        ...

    def height_above(self, points: np.ndarray) -> np.ndarray:
        """Distance of each point (N×3) [m] above the ground along the local normal (negative below) [m]."""
        ...

    def geoms(self) -> tuple[TerrainGeom, ...]:
        """The geometry the simulation builds (every geom collides with the robot)."""
        ...


@njit(cache=True)
def first_outside(xy: np.ndarray, x0: float, x1: float, y0: float, y1: float) -> int:
    """Index of the first row (x, y) of ``xy`` outside [x0, x1] × [y0, y1] or not finite, −1 if none."""
    for i in range(xy.shape[0]):
        x = xy[i, 0]
        y = xy[i, 1]
        if not (x0 <= x <= x1 and y0 <= y <= y1):  # also catches NaN
            return i
    return -1


def check_in_extent(extent_m: tuple[tuple[float, float], tuple[float, float]], xy: np.ndarray, name: str) -> None:
    """Raise :class:`TerrainQueryError` naming the first (x, y) of ``xy`` (…×2) outside ``extent_m``, or a
    non-finite one."""
    xy = np.ascontiguousarray(xy, dtype=float).reshape(-1, 2)
    (x0, x1), (y0, y1) = extent_m
    i = first_outside(xy, x0, x1, y0, y1)
    if i >= 0:
        x, y = xy[i]
        raise TerrainQueryError(f"{name} queried at (x, y) = ({x}, {y}) m, outside its extent x in [{x0}, {x1}] m, "
                                f"y in [{y0}, {y1}] m")
