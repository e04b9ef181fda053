"""What every terrain that is a graph z = h(x, y) answers the same way, given its heights and normals at points.

A subclass implements ``_heights_normals(xy) -> (N heights, N×3 unit normals)`` for rows of ``xy`` inside its extent;
this base adds the protocol's queries (:class:`~controllers.terrain.base.Terrain`): extent checks, the tangent plane
under each point, the height of points above the ground along the local normal.
"""

from __future__ import annotations

import numpy as np

from controllers.terrain.base import check_in_extent


class GraphTerrain:
    """Shared queries of a terrain z = h(x, y); see the module docstring."""

    constant_tangent_plane = False
    """Stairs, blocks and heightfields change their tangent plane from place to place."""

    name = "terrain"

    extent_m: tuple[tuple[float, float], tuple[float, float]]

    def _heights_normals(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _checked(self, xy) -> np.ndarray:
        """``xy`` as a C-contiguous float N×2 array, every row inside the extent (else :class:`TerrainQueryError`
        naming the first one outside)."""
        xy = np.ascontiguousarray(xy, dtype=float).reshape(-1, 2)
        check_in_extent(self.extent_m, xy, self.name)
        return xy

    def height(self, x: float, y: float) -> float:
        return float(self._heights_normals(self._checked(np.array([x, y])))[0][0])

    def normal(self, x: float, y: float) -> np.ndarray:
        return self._heights_normals(self._checked(np.array([x, y])))[1][0].copy()

    def heights_and_normals(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._heights_normals(self._checked(xy))

    def local_planes(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The point of the ground under each row of ``xy`` and the normal there: (N×3, N×3)."""
        xy = self._checked(xy)
        h, n = self._heights_normals(xy)
        points = np.empty((xy.shape[0], 3))
        points[:, :2], points[:, 2] = xy, h
        return points, n

    def height_above(self, points: np.ndarray) -> np.ndarray:
        """Distance above the local tangent plane along its normal [m] (for a flat top, z − h)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        xy = self._checked(points[:, :2])
        h, n = self._heights_normals(xy)
        return (points[:, 2] - h) * n[:, 2]


def up_normals(count: int) -> np.ndarray:
    """``count`` copies of the world's up direction (N×3)."""
    n = np.zeros((count, 3))
    n[:, 2] = 1.0
    return n
