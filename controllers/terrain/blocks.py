"""Random blocks on a flat floor: square boxes of one height, scattered from a seed, none near the start.

``density`` is the share of the region the blocks' footprints would cover without overlap (0.2: a fifth); the
count is ``round(density · area / size_m²)``. Block centres are uniform in the region, redrawn (from the same
seed) while a block's footprint comes within ``clear_radius_m`` of the origin, where the robot starts. The
height is ``height_m`` on a block's top, 0 elsewhere; tops and floor are level (normal up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from controllers.terrain.base import TerrainGeom
from controllers.terrain.graph import GraphTerrain, up_normals


@dataclass(frozen=True)
class Blocks(GraphTerrain):
    """See the module docstring.

    Attributes:
        height_m: block height, in (0, 0.3] m.
        size_m: side of a block's square footprint, in [0.05, 2] m.
        density: covered share of the region, in (0, 0.6].
        seed: the generator's seed (numpy's ``default_rng``).
        region_m: ((x0, x1), (y0, y1)) where blocks lie [m].
        clear_radius_m: no block within this distance of the origin [m].
        half_extent_m: queries are answered for |x|, |y| within this [m].
    """

    height_m: float = 0.05
    size_m: float = 0.3
    density: float = 0.2
    seed: int = 0
    region_m: tuple[tuple[float, float], tuple[float, float]] = ((0.6, 12.0), (-1.5, 1.5))
    clear_radius_m: float = 0.6
    half_extent_m: float = 50.0
    _boxes: np.ndarray = field(init=False, repr=False, compare=False)

    name = "blocks"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.height_m) and 0.0 < self.height_m <= 0.3):
            raise ValueError(f"blocks height_m must be in (0, 0.3] m, got {self.height_m!r}")
        if not (math.isfinite(self.size_m) and 0.05 <= self.size_m <= 2.0):
            raise ValueError(f"blocks size_m must be in [0.05, 2] m, got {self.size_m!r}")
        if not (math.isfinite(self.density) and 0.0 < self.density <= 0.6):
            raise ValueError(f"blocks density must be in (0, 0.6], got {self.density!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"blocks seed must be an integer >= 0, got {self.seed!r}")
        (x0, x1), (y0, y1) = self.region_m
        if not (x1 > x0 and y1 > y0 and max(map(abs, (x0, x1, y0, y1))) < self.half_extent_m):
            raise ValueError(f"blocks region_m must be a non-empty box inside the extent, got {self.region_m!r}")
        rng = np.random.default_rng(self.seed)
        count = max(1, round(self.density * (x1 - x0) * (y1 - y0) / self.size_m**2))
        half = 0.5 * self.size_m
        centres = []
        for _ in range(100 * count):
            if len(centres) == count:
                break
            c = rng.uniform((x0 + half, y0 + half), (x1 - half, y1 - half))
            nearest = np.clip(np.zeros(2), c - half, c + half)  # the footprint's point nearest the origin
            if np.linalg.norm(nearest) >= self.clear_radius_m:
                centres.append(c)
        boxes = np.array(centres).reshape(-1, 2)
        boxes.setflags(write=False)
        object.__setattr__(self, "_boxes", boxes)

    @property
    def extent_m(self) -> tuple[tuple[float, float], tuple[float, float]]:
        r = self.half_extent_m
        return ((-r, r), (-r, r))

    @property
    def centres_m(self) -> np.ndarray:
        """The blocks' centres (N×2) [m], read-only."""
        return self._boxes

    def _on_block(self, xy: np.ndarray) -> np.ndarray:
        return _on_blocks(self._boxes, 0.5 * self.size_m, xy)

    def _heights_normals(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.where(self._on_block(xy), self.height_m, 0.0), up_normals(len(xy))

    def geoms(self) -> tuple[TerrainGeom, ...]:
        half = 0.5 * self.size_m
        geoms = [TerrainGeom(name="floor", kind="plane", pos=(0.0, 0.0, 0.0), quat_wxyz=(1.0, 0.0, 0.0, 0.0),
                             size=(0.0, 0.0, 0.05))]
        for i, (x, y) in enumerate(self._boxes):
            geoms.append(TerrainGeom(name=f"block_{i}", kind="box", pos=(float(x), float(y), 0.5 * self.height_m),
                                     quat_wxyz=(1.0, 0.0, 0.0, 0.0), size=(half, half, 0.5 * self.height_m)))
        return tuple(geoms)

    def edge_distance(self, xy: np.ndarray) -> np.ndarray:
        """Distance from each point to the nearest block edge (inside or outside a block) [m]."""
        return _edge_distances(self._boxes, 0.5 * self.size_m, self._checked(xy))


@njit(cache=True)
def _on_blocks(centres: np.ndarray, half: float, xy: np.ndarray) -> np.ndarray:
    """Whether each row of ``xy`` lies on a block's footprint (closed squares of half-side ``half``)."""
    on = np.zeros(xy.shape[0], dtype=np.bool_)
    for k in range(xy.shape[0]):
        for b in range(centres.shape[0]):
            if abs(xy[k, 0] - centres[b, 0]) <= half and abs(xy[k, 1] - centres[b, 1]) <= half:
                on[k] = True
                break
    return on


@njit(cache=True)
def _edge_distances(centres: np.ndarray, half: float, xy: np.ndarray) -> np.ndarray:
    """Distance from each row of ``xy`` to the nearest side of any block footprint, from inside or outside [m]."""
    out = np.empty(xy.shape[0])
    for k in range(xy.shape[0]):
        best = np.inf
        for b in range(centres.shape[0]):
            dx = abs(xy[k, 0] - centres[b, 0]) - half  # < 0 inside the footprint's slab
            dy = abs(xy[k, 1] - centres[b, 1]) - half
            if dx <= 0.0 and dy <= 0.0:
                d = -max(dx, dy)
            else:
                d = np.sqrt(max(dx, 0.0) ** 2 + max(dy, 0.0) ** 2)
            best = min(best, d)
        out[k] = best
    return out


def blocks(height_m: float = 0.05, size_m: float = 0.3, density: float = 0.2, seed: int = 0, **more) -> Blocks:
    """Random blocks; see :class:`Blocks` (``more``: its other fields)."""
    return Blocks(height_m=height_m, size_m=size_m, density=density, seed=seed, **more)
