"""A composite of regions: each rectangle of the ground is one terrain (stairs, blocks, a height field, a level
platform), the rest a flat floor at z = 0.

A point belongs to the first part whose region ``[x0, x1) × [y0, y1)`` holds it, and the ground there is that
part's; outside every region it is the floor. The simulation builds the floor plane and each part's geoms clipped to
its region (boxes cut at the region's sides), so both sides see the same piecewise surface. The floor plane is
infinite and lies under every part, so a part may not dip below it: a height field part is laid on the floor with its
``offset_m`` (e.g. its amplitude), and its region is its grid. Region sides are edges (heights jump there), so
:meth:`Composite.edge_distance` counts them besides each part's own edges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.terrain.base import TerrainGeom
from controllers.terrain.graph import GraphTerrain, up_normals
from controllers.terrain.heightfield import Heightfield
from controllers.terrain.kinds import LEAF_KINDS, build_terrain, describe_terrain
from controllers.terrain.plane import Plane

FLOOR = "floor"


@dataclass(frozen=True)
class Part:
    """One region of a composite: ``terrain`` (a Terrain, or its dict) over ``region_m`` ((x0, x1), (y0, y1)) [m]
    (for a height field: its grid, which is the default)."""

    terrain: Any
    region_m: tuple[tuple[float, float], tuple[float, float]] | None = None


@dataclass(frozen=True)
class Composite(GraphTerrain):
    """See the module docstring.

    Attributes:
        parts: the regions, each a :class:`Part` or a dict ``{"terrain": ..., "region_m": ...}``; earlier parts win
            where regions overlap.
        half_extent_m: queries are answered for |x|, |y| within this [m] (the floor's extent).
    """

    parts: tuple = ()
    half_extent_m: float = 50.0
    _terrains: tuple = field(init=False, repr=False, compare=False)
    _regions: np.ndarray = field(init=False, repr=False, compare=False)
    _steps: np.ndarray = field(init=False, repr=False, compare=False)

    name = "composite"

    def __post_init__(self) -> None:

        if not (math.isfinite(self.half_extent_m) and self.half_extent_m > 0):
            raise ValueError(f"composite half_extent_m must be a finite number > 0 m, got {self.half_extent_m!r}")
        if isinstance(self.parts, (str, bytes)) or not hasattr(self.parts, "__iter__") or len(self.parts) == 0:
            raise ValueError(f"composite parts must be a non-empty list of {{'terrain': ..., 'region_m': ...}}, got "
                             f"{self.parts!r}")
        parts, terrains, regions = [], [], []
        for i, raw in enumerate(self.parts):
            part = raw if isinstance(raw, Part) else _part_from(raw, i)
            nested = isinstance(part.terrain, Composite) or (isinstance(part.terrain, dict)
                                                              and part.terrain.get("kind") == "composite")
            if nested:
                raise ValueError(f"composite part {i}: a composite inside a composite is not supported")
            terrain = build_terrain(part.terrain, LEAF_KINDS)
            region = _region(terrain, part.region_m, i, self.half_extent_m)
            _check_part(terrain, region, i)
            parts.append(Part(terrain=terrain, region_m=region))
            terrains.append(terrain)
            regions.append([region[0][0], region[0][1], region[1][0], region[1][1]])
        boxes = np.array(regions, dtype=float)
        boxes.setflags(write=False)
        object.__setattr__(self, "parts", tuple(parts))
        object.__setattr__(self, "_terrains", tuple(terrains))
        object.__setattr__(self, "_regions", boxes)
        object.__setattr__(self, "_steps", self._sides_with_steps())

    @property
    def extent_m(self) -> tuple[tuple[float, float], tuple[float, float]]:
        r = self.half_extent_m
        return ((-r, r), (-r, r))

    def _owner(self, xy: np.ndarray) -> np.ndarray:
        """Index of the part whose region holds each row of ``xy``, −1 for the floor."""
        owner = np.full(len(xy), -1)
        for i in range(len(self._terrains) - 1, -1, -1):  # earlier parts overwrite later ones
            x0, x1, y0, y1 = self._regions[i]
            inside = (xy[:, 0] >= x0) & (xy[:, 0] < x1) & (xy[:, 1] >= y0) & (xy[:, 1] < y1)
            owner[inside] = i
        return owner

    def _heights_normals(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        owner = self._owner(xy)
        h = np.zeros(len(xy))
        n = up_normals(len(xy))
        for i in np.unique(owner[owner >= 0]):
            rows = owner == i
            h[rows], n[rows] = self._terrains[i].heights_and_normals(xy[rows])
        return h, n

    def _sides_with_steps(self) -> np.ndarray:
        """For each region, whether its sides (x0, x1, y0, y1) are edges: the ground just inside and just outside
        differs somewhere along the side (sampled every 1 cm); a side where the ground goes on level is none."""
        eps = 1e-6
        steps = np.zeros((len(self._regions), 4), dtype=bool)
        for i, (x0, x1, y0, y1) in enumerate(self._regions):
            ys = np.linspace(y0, y1, max(2, int((y1 - y0) / 0.01) + 1))[1:-1]
            xs = np.linspace(x0, x1, max(2, int((x1 - x0) / 0.01) + 1))[1:-1]
            sides = (  # (inside, outside) points along each side
                (np.c_[np.full_like(ys, x0 + eps), ys], np.c_[np.full_like(ys, x0 - eps), ys]),
                (np.c_[np.full_like(ys, x1 - eps), ys], np.c_[np.full_like(ys, x1 + eps), ys]),
                (np.c_[xs, np.full_like(xs, y0 + eps)], np.c_[xs, np.full_like(xs, y0 - eps)]),
                (np.c_[xs, np.full_like(xs, y1 - eps)], np.c_[xs, np.full_like(xs, y1 + eps)]))
            for k, (inside, outside) in enumerate(sides):
                keep = np.all(np.abs(outside) < self.half_extent_m, axis=1)
                if keep.any():
                    h_in = self._heights_normals(inside[keep])[0]
                    h_out = self._heights_normals(outside[keep])[0]
                    steps[i, k] = bool(np.max(np.abs(h_in - h_out)) > 1e-4)
        steps.setflags(write=False)
        return steps

    def geoms(self) -> tuple[TerrainGeom, ...]:
        """The floor plane and every part's geoms within its region (boxes clipped, height fields as they are)."""
        geoms = [TerrainGeom(name=FLOOR, kind="plane", pos=(0.0, 0.0, 0.0), quat_wxyz=(1.0, 0.0, 0.0, 0.0),
                             size=(0.0, 0.0, 0.05))]
        for i, terrain in enumerate(self._terrains):
            x0, x1, y0, y1 = self._regions[i]
            for g in _part_geoms(terrain, self._regions[i]):
                if g.kind == "box":
                    lo = np.maximum(np.subtract(g.pos[:2], g.size[:2]), (x0, y0))
                    hi = np.minimum(np.add(g.pos[:2], g.size[:2]), (x1, y1))
                    if np.any(hi - lo <= 1e-9):
                        continue
                    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
                    g = TerrainGeom(name=g.name, kind="box", pos=(float(centre[0]), float(centre[1]), g.pos[2]),
                                    quat_wxyz=g.quat_wxyz, size=(float(half[0]), float(half[1]), g.size[2]))
                geoms.append(TerrainGeom(name=f"part{i}_{g.name}", kind=g.kind, pos=g.pos, quat_wxyz=g.quat_wxyz,
                                         size=g.size, hfield=g.hfield))
        return tuple(geoms)

    def edge_distance(self, xy: np.ndarray) -> np.ndarray:
        """Distance from each point to the nearest edge [m]: a region's side where the ground steps (see
        :meth:`_sides_with_steps`) or, within a part, that part's own edges (a step's riser, a block's side)."""
        xy = self._checked(xy)
        d = np.full(len(xy), np.inf)
        for i, (x0, x1, y0, y1) in enumerate(self._regions):
            for k, (a, b, along, fixed) in enumerate(((y0, y1, 1, x0), (y0, y1, 1, x1), (x0, x1, 0, y0), (x0, x1, 0, y1))):
                if not self._steps[i, k]:
                    continue
                t = np.clip(xy[:, along], a, b)  # the side's point nearest each point
                gap_along = xy[:, along] - t
                gap_across = xy[:, 1 - along] - fixed
                d = np.minimum(d, np.hypot(gap_along, gap_across))
        owner = self._owner(xy)
        for i in np.unique(owner[owner >= 0]):
            own = getattr(self._terrains[i], "edge_distance", None)
            if own is not None:
                rows = owner == i
                d[rows] = np.minimum(d[rows], own(xy[rows]))
        return d

    def describe_parts(self) -> list[dict[str, Any]]:
        """The parts as dicts (for JSON outputs)."""

        return [{"terrain": describe_terrain(p.terrain, LEAF_KINDS), "region_m": [list(r) for r in p.region_m]} for p in self.parts]


def _part_from(raw: Any, i: int) -> Part:
    if not isinstance(raw, dict) or "terrain" not in raw or set(raw) - {"terrain", "region_m"}:
        raise ValueError(f"composite part {i} must be {{'terrain': ..., 'region_m': ((x0, x1), (y0, y1))}}, got {raw!r}")
    return Part(terrain=raw["terrain"], region_m=raw.get("region_m"))


def _region(terrain, region_m, i: int, half_extent_m: float) -> tuple[tuple[float, float], tuple[float, float]]:

    if region_m is None:
        if not isinstance(terrain, Heightfield):
            raise ValueError(f"composite part {i} ({getattr(terrain, 'name', terrain)}) needs a region_m "
                             "((x0, x1), (y0, y1)) [m]")
        region_m = terrain.extent_m
    try:
        (x0, x1), (y0, y1) = ((float(a), float(b)) for a, b in region_m)
    except (TypeError, ValueError):
        raise ValueError(f"composite part {i} region_m must be ((x0, x1), (y0, y1)) [m], got {region_m!r}") from None
    if not all(map(math.isfinite, (x0, x1, y0, y1))) or not (x1 > x0 and y1 > y0):
        raise ValueError(f"composite part {i} region_m must be a non-empty box, got {region_m!r}")
    if max(map(abs, (x0, x1, y0, y1))) > half_extent_m:
        raise ValueError(f"composite part {i} region_m {region_m!r} reaches beyond the composite's half_extent_m "
                         f"{half_extent_m} m")
    (ex0, ex1), (ey0, ey1) = terrain.extent_m
    if not (ex0 <= x0 and x1 <= ex1 and ey0 <= y0 and y1 <= ey1):
        raise ValueError(f"composite part {i} region_m {region_m!r} is not within its terrain's extent "
                         f"{terrain.extent_m}")
    return ((x0, x1), (y0, y1))


def _check_part(terrain, region, i: int) -> None:
    """A part must not dip below the floor, and a height field's region must be its grid."""

    if isinstance(terrain, Plane):
        if not np.allclose(terrain.normal_w, (0.0, 0.0, 1.0), atol=1e-12):
            raise ValueError(f"composite part {i}: a plane part must be level (a platform), got normal "
                             f"{terrain.normal_w}; a sloped plane is infinite in the simulation")
        if terrain.point[2] < 0:
            raise ValueError(f"composite part {i}: a platform may not lie below the floor (z = 0), got "
                             f"z = {terrain.point[2]} m")
    if isinstance(terrain, Heightfield):
        if not np.allclose(region, terrain.extent_m, atol=1e-9):
            raise ValueError(f"composite part {i}: a height field's region_m must be its grid {terrain.extent_m} "
                             f"(give the grid as the heightfield's region_m), got {region}")
        if terrain.grid_m.min() < -1e-9:
            raise ValueError(f"composite part {i}: the height field dips to {terrain.grid_m.min():.4f} m, below the "
                             f"floor (z = 0); lay it on the floor with offset_m ≥ {-terrain.grid_m.min():.4f} m")


def _part_geoms(terrain, region: np.ndarray) -> list[TerrainGeom]:
    """A part's own geoms for a composite: its floor plane dropped (the composite has one), a platform as a box."""

    if isinstance(terrain, Plane):
        top = float(terrain.point[2])
        if top <= 0.0:
            return []
        x0, x1, y0, y1 = (float(v) for v in region)
        return [TerrainGeom(name="platform", kind="box", pos=(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * top),
                            quat_wxyz=(1.0, 0.0, 0.0, 0.0), size=(0.5 * (x1 - x0), 0.5 * (y1 - y0), 0.5 * top))]
    geoms = []
    for g in terrain.geoms():
        if g.kind == "plane":
            if g.pos[2] != 0.0 or g.quat_wxyz != (1.0, 0.0, 0.0, 0.0):
                raise ValueError(f"composite: {terrain.name}'s plane {g.name} is not the floor at z = 0")
            continue
        if g.kind == "box" and g.quat_wxyz != (1.0, 0.0, 0.0, 0.0):
            raise ValueError(f"composite: {terrain.name}'s box {g.name} is rotated; only axis-aligned boxes are clipped")
        geoms.append(g)
    return geoms


def composite(*parts: Any, half_extent_m: float = 50.0) -> Composite:
    """A composite of ``parts`` (each a :class:`Part`, a ``(terrain, region_m)`` pair or a dict); see
    :class:`Composite`."""
    normalised = [Part(*p) if isinstance(p, tuple) else p for p in parts]
    return Composite(parts=tuple(normalised), half_extent_m=half_extent_m)
