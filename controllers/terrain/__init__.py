"""Terrain: the ground's height and normal at any (x, y), and the geometry the simulation builds from it.

One :class:`~controllers.terrain.base.Terrain` protocol is read by the scene (its geoms), the gaits (footholds
on the surface, per-foot normals), the metrics and the fall check; :func:`plane` is the flat floor and the
slope. Heightfields, stairs and blocks are further implementations of the same protocol.
"""

from controllers.terrain.base import Terrain, TerrainGeom, TerrainQueryError
from controllers.terrain.plane import Plane, plane

__all__ = ["Plane", "Terrain", "TerrainGeom", "TerrainQueryError", "plane"]
