"""A terrain from its description: a :class:`~controllers.terrain.base.Terrain`, or a dict naming its kind and fields
(what ``ScenarioConfig(terrain=...)`` and ``gym.make(..., scenario={"terrain": {...}})`` take)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from controllers.terrain.base import Terrain
from controllers.terrain.blocks import Blocks
from controllers.terrain.composite import Composite
from controllers.terrain.heightfield import Heightfield
from controllers.terrain.plane import Plane
from controllers.terrain.stairs import Stairs

KINDS = {"plane": Plane, "stairs": Stairs, "blocks": Blocks, "heightfield": Heightfield, "composite": Composite}
"""The terrain kinds a dict may name, and the class its other keys configure."""


def make_terrain(spec: Any) -> Terrain:
    """``spec`` as a terrain: a Terrain is returned as it is; ``{"kind": "stairs", "rise_m": 0.1, ...}`` builds one
    (its keys are the class's fields; tuples may come as lists). A clear ``ValueError`` otherwise."""
    if isinstance(spec, Terrain) and not isinstance(spec, Mapping):
        return spec
    if not isinstance(spec, Mapping):
        raise ValueError(f"terrain must be a controllers.terrain.Terrain or a dict with a 'kind' of {sorted(KINDS)}, "
                         f"got {spec!r}")
    fields = dict(spec)
    kind = fields.pop("kind", None)
    if kind not in KINDS:
        raise ValueError(f"terrain kind must be one of {sorted(KINDS)}, got {kind!r}")
    cls = KINDS[kind]
    allowed = [f for f in cls.__dataclass_fields__ if not f.startswith("_")]
    unknown = sorted(set(fields) - set(allowed))
    if unknown:
        raise ValueError(f"unknown {kind} terrain fields {unknown}; {kind} takes {allowed}")
    for key, value in fields.items():
        if kind == "composite" and key == "parts":
            fields[key] = tuple(value) if isinstance(value, list) else value
        elif isinstance(value, list):
            fields[key] = tuple(tuple(v) if isinstance(v, list) else v for v in value)
    return cls(**fields)


def describe(terrain: Terrain) -> dict[str, Any]:
    """The terrain as the dict :func:`make_terrain` takes (for JSON outputs)."""
    kind = next((k for k, c in KINDS.items() if isinstance(terrain, c)), type(terrain).__name__)
    fields = getattr(terrain, "__dataclass_fields__", {})
    described = {"kind": kind, **{f: getattr(terrain, f) for f in fields if not f.startswith("_")}}
    if isinstance(terrain, Composite):
        described["parts"] = terrain.describe_parts()
    return described
