"""Terrain: the ground's height and normal at any (x, y), and the geometry the simulation builds from it.

One :class:`~controllers.terrain.base.Terrain` protocol is read by the scene (its geoms), the gaits (footholds
on the surface, per-foot normals), the metrics and the fall check: :func:`plane` (the flat floor and the slope),
:func:`stairs`, :func:`blocks` (random boxes), :func:`heightfield` (smooth random ground, a MuJoCo height
field) and :func:`composite` (regions of those on a floor); :func:`make_terrain` builds any of them from a dict.
"""

from controllers.terrain.base import Terrain, TerrainGeom, TerrainQueryError
from controllers.terrain.blocks import Blocks, blocks
from controllers.terrain.composite import Composite, Part, composite
from controllers.terrain.edges import safe_foothold as safe_foothold_of
from controllers.terrain.factory import KINDS, describe, make_terrain
from controllers.terrain.heightfield import Heightfield, heightfield
from controllers.terrain.plane import Plane, plane
from controllers.terrain.stairs import Stairs, stairs

__all__ = ["KINDS", "Blocks", "Composite", "Heightfield", "Part", "Plane", "Stairs", "Terrain", "TerrainGeom", "TerrainQueryError",
           "blocks", "composite", "describe", "safe_foothold_of", "heightfield", "make_terrain", "plane", "stairs"]
