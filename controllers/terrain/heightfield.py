"""Smooth random ground as a MuJoCo height field, with the same height function on the controller's side.

The elevation is a sum of ``N_WAVES`` plane waves of wavelength ``wavelength_m`` (±30 %), random directions and
phases from ``seed``, scaled so that its largest |value| on the grid is ``amplitude_m``, and faded to zero within
``flat_radius_m`` of the origin (the robot stands there at reset; a smoothstep over the next metre). It is sampled
on a grid of ``resolution_m`` and MuJoCo triangulates each grid cell along the diagonal from its (x, y)-lowest to
its highest corner (measured with ray casts); :meth:`Heightfield._heights_normals` interpolates on those same
triangles, from the same float32 samples MuJoCo stores, so the simulation and the controller see one surface
(``tests/test_terrain.py`` ray-casts MuJoCo against it). Outside the grid there is no ground: queries raise.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from controllers.terrain.base import TerrainGeom, check_in_extent, first_outside
from controllers.terrain.graph import GraphTerrain

N_WAVES = 16
BASE_THICKNESS_M = 0.1
"""MuJoCo's height-field base: the solid below the lowest sample [m]."""


@dataclass(frozen=True)
class Heightfield(GraphTerrain):
    """See the module docstring.

    Attributes:
        amplitude_m: largest |elevation| [m], in (0, 0.3].
        wavelength_m: the waves' wavelength [m], in [0.2, 10].
        seed: the generator's seed (numpy's ``default_rng``).
        region_m: ((x0, x1), (y0, y1)) the grid covers [m], at least 1 m each way (alone, the robot's start at the
            origin must lie on it; as a part of a composite, anywhere).
        resolution_m: grid spacing [m], in [0.01, 0.5] (and ≤ wavelength / 4).
        flat_radius_m: flat within this distance of the origin [m].
        offset_m: added to every height [m] (e.g. ``amplitude_m``, to lay the ground on a floor at z = 0 as a
            part of a :class:`~controllers.terrain.composite.Composite`).
    """

    amplitude_m: float = 0.03
    wavelength_m: float = 1.0
    seed: int = 0
    region_m: tuple[tuple[float, float], tuple[float, float]] = ((-2.0, 14.0), (-3.0, 3.0))
    resolution_m: float = 0.05
    flat_radius_m: float = 0.5
    offset_m: float = 0.0
    _grid: np.ndarray = field(init=False, repr=False, compare=False)
    _zmin: float = field(init=False, repr=False, compare=False)
    _elev: float = field(init=False, repr=False, compare=False)
    _norm32: np.ndarray = field(init=False, repr=False, compare=False)

    name = "heightfield"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.amplitude_m) and 0.0 < self.amplitude_m <= 0.3):
            raise ValueError(f"heightfield amplitude_m must be in (0, 0.3] m, got {self.amplitude_m!r}")
        if not (math.isfinite(self.wavelength_m) and 0.2 <= self.wavelength_m <= 10.0):
            raise ValueError(f"heightfield wavelength_m must be in [0.2, 10] m, got {self.wavelength_m!r}")
        if not (math.isfinite(self.resolution_m) and 0.01 <= self.resolution_m <= min(0.5, self.wavelength_m / 4)):
            raise ValueError(f"heightfield resolution_m must be in [0.01, min(0.5, wavelength/4)] m, got "
                             f"{self.resolution_m!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"heightfield seed must be an integer >= 0, got {self.seed!r}")
        if not (math.isfinite(self.offset_m) and abs(self.offset_m) <= 1.0):
            raise ValueError(f"heightfield offset_m must be a finite number in [-1, 1] m, got {self.offset_m!r}")
        (x0, x1), (y0, y1) = self.region_m
        if not (x1 - x0 >= 1.0 and y1 - y0 >= 1.0 and max(map(abs, (x0, x1, y0, y1))) < 100.0):
            raise ValueError(f"heightfield region_m must span at least 1 m along x and y within 100 m of the origin, "
                             f"got {self.region_m!r}")
        ncol = int(round((x1 - x0) / self.resolution_m)) + 1
        nrow = int(round((y1 - y0) / self.resolution_m)) + 1
        if nrow * ncol > 2_000_000:
            raise ValueError(f"heightfield grid of {nrow}×{ncol} samples is too large (region / resolution)")
        x = x0 + self.resolution_m * np.arange(ncol)
        y = y0 + self.resolution_m * np.arange(nrow)
        X, Y = np.meshgrid(x, y)  # rows: y, columns: x (MuJoCo's layout)
        rng = np.random.default_rng(self.seed)
        k = 2 * np.pi / (self.wavelength_m * rng.uniform(0.7, 1.3, N_WAVES))
        angle = rng.uniform(0, 2 * np.pi, N_WAVES)
        phase = rng.uniform(0, 2 * np.pi, N_WAVES)
        Z = np.zeros_like(X)
        for i in range(N_WAVES):
            Z += np.sin(k[i] * (np.cos(angle[i]) * X + np.sin(angle[i]) * Y) + phase[i])
        r = np.hypot(X, Y)
        s = np.clip((r - self.flat_radius_m) / 1.0, 0.0, 1.0)
        Z *= s * s * (3 - 2 * s)
        Z *= self.amplitude_m / np.max(np.abs(Z))
        zmin, zmax = float(Z.min()), float(Z.max())
        elev = max(zmax - zmin, 1e-6)
        norm32 = ((Z - zmin) / elev).astype(np.float32)  # what MuJoCo stores
        zmin += self.offset_m
        grid = zmin + norm32.astype(float) * elev
        grid.setflags(write=False)
        norm32.setflags(write=False)
        object.__setattr__(self, "_grid", grid)
        object.__setattr__(self, "_zmin", zmin)
        object.__setattr__(self, "_elev", elev)
        object.__setattr__(self, "_norm32", norm32)

    @property
    def extent_m(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The grid's extent (``region_m``, its far edges rounded to the grid) [m]."""
        (x0, _), (y0, _) = self.region_m
        nrow, ncol = self._grid.shape
        return ((x0, x0 + (ncol - 1) * self.resolution_m), (y0, y0 + (nrow - 1) * self.resolution_m))

    @functools.cached_property
    def max_gradient(self) -> float:
        """The steepest triangle's gradient |∇h| (tan of its inclination) [-], computed once (every control loop's
        reset checks it)."""
        H, r = self._grid, self.resolution_m
        d00_10 = H[:-1, 1:] - H[:-1, :-1]  # the cells' edges: along x at the low row, …
        d10_11 = H[1:, 1:] - H[:-1, 1:]  # along y at the high column (the lower triangle: 00, 10, 11)
        d01_11 = H[1:, 1:] - H[1:, :-1]  # along x at the high row, …
        d00_01 = H[1:, :-1] - H[:-1, :-1]  # along y at the low column (the upper triangle: 00, 01, 11)
        lower = np.hypot(d00_10, d10_11)
        upper = np.hypot(d01_11, d00_01)
        return float(max(lower.max(), upper.max()) / r)

    @property
    def grid_m(self) -> np.ndarray:
        """The sampled heights (rows along y, columns along x) [m], read-only."""
        return self._grid

    def _heights_normals(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        (x0, _), (y0, _) = self.region_m
        return _interpolate(self._grid, x0, y0, self.resolution_m, xy)

    def local_planes(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The point of the ground under each row of ``xy`` and the normal there: (N×3, N×3), in one compiled call
        (the simulation asks at every control tick)."""
        xy = np.ascontiguousarray(xy, dtype=float).reshape(-1, 2)
        (x0, x1), (y0, y1) = extent = self.extent_m
        points, normals = np.empty((xy.shape[0], 3)), np.empty((xy.shape[0], 3))
        if _planes_into(self._grid, x0, y0, x1, y1, self.resolution_m, xy, points, normals) >= 0:
            check_in_extent(extent, xy, self.name)  # raises, naming the point and the extent
        return points, normals

    def geoms(self) -> tuple[TerrainGeom, ...]:
        (x0, x1), (y0, y1) = self.region_m
        nrow, ncol = self._grid.shape
        rx = 0.5 * (ncol - 1) * self.resolution_m
        ry = 0.5 * (nrow - 1) * self.resolution_m
        return (TerrainGeom(name="heightfield", kind="hfield", pos=(x0 + rx, y0 + ry, self._zmin),
                            quat_wxyz=(1.0, 0.0, 0.0, 0.0), size=(rx, ry, self._elev),
                            hfield=(nrow, ncol, BASE_THICKNESS_M, self._norm32)),)


@njit(cache=True, inline="always")
def _triangle_at(H: np.ndarray, x0: float, y0: float, step: float, x: float, y: float) -> tuple[float, float, float]:
    """Height [m] and the gradient's components (∂h/∂x, ∂h/∂y) [-] at (x, y) on MuJoCo's triangles of the grid ``H``
    (rows along y from ``y0``, columns along x from ``x0``, spacing ``step`` [m]): in the cell (i, j), the triangle
    (00, 10, 11) below the diagonal from its (x, y)-lowest to its highest corner (fu ≥ fv), else (00, 01, 11)."""
    nrow, ncol = H.shape
    u = (x - x0) / step
    v = (y - y0) / step
    j = min(max(int(np.floor(u)), 0), ncol - 2)
    i = min(max(int(np.floor(v)), 0), nrow - 2)
    fu, fv = u - j, v - i
    h00, h10, h01, h11 = H[i, j], H[i, j + 1], H[i + 1, j], H[i + 1, j + 1]
    if fu >= fv:
        hx, hy = h10 - h00, h11 - h10
    else:
        hx, hy = h11 - h01, h01 - h00
    return h00 + fu * hx + fv * hy, hx / step, hy / step


@njit(cache=True, inline="always")
def _unit_normal_into(gx: float, gy: float, out: np.ndarray) -> None:
    """The unit normal of a surface of gradient (gx, gy) [-]."""
    norm = np.sqrt(gx * gx + gy * gy + 1.0)
    out[0], out[1], out[2] = -gx / norm, -gy / norm, 1.0 / norm


@njit(cache=True)
def _interpolate(H: np.ndarray, x0: float, y0: float, step: float, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heights (N) [m] and unit normals (N×3) at the rows of ``xy`` (:func:`_triangle_at`)."""
    n = xy.shape[0]
    h = np.empty(n)
    normals = np.empty((n, 3))
    for k in range(n):
        h[k], gx, gy = _triangle_at(H, x0, y0, step, xy[k, 0], xy[k, 1])
        _unit_normal_into(gx, gy, normals[k])
    return h, normals


@njit(cache=True)
def _planes_into(H: np.ndarray, x0: float, y0: float, x1: float, y1: float, step: float, xy: np.ndarray,
                 points: np.ndarray, normals: np.ndarray) -> int:
    """The tangent plane at each row of ``xy``: ``points`` (x, y, h) [m] and unit ``normals`` (N×3, written), in one
    call; returns the index of the first row outside [x0, x1] × [y0, y1] or not finite (nothing written), else −1."""
    outside = first_outside(xy, x0, x1, y0, y1)
    if outside >= 0:
        return outside
    for k in range(xy.shape[0]):
        h, gx, gy = _triangle_at(H, x0, y0, step, xy[k, 0], xy[k, 1])
        points[k, 0], points[k, 1], points[k, 2] = xy[k, 0], xy[k, 1], h
        _unit_normal_into(gx, gy, normals[k])
    return -1


def heightfield(amplitude_m: float = 0.03, wavelength_m: float = 1.0, seed: int = 0, **more) -> Heightfield:
    """Smooth random ground; see :class:`Heightfield` (``more``: its other fields)."""
    return Heightfield(amplitude_m=amplitude_m, wavelength_m=wavelength_m, seed=seed, **more)
