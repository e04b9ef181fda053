"""The leaf terrain kinds (every kind but the composite) and how a dict builds or describes a terrain of given kinds.

:mod:`controllers.terrain.factory` adds the composite to these; the composite builds its parts from them (a composite
inside a composite is not supported).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from controllers.terrain.base import Terrain
from controllers.terrain.blocks import Blocks
from controllers.terrain.heightfield import Heightfield
from controllers.terrain.plane import Plane
from controllers.terrain.stairs import Stairs

LEAF_KINDS = {"plane": Plane, "stairs": Stairs, "blocks": Blocks, "heightfield": Heightfield}
"""The terrain kinds that hold no other terrain, and the class its other keys configure."""


def build_terrain(spec: Any, kinds: Mapping[str, type]) -> Terrain:
    """``spec`` as a terrain of one of ``kinds``: a Terrain is returned as it is; ``{"kind": "stairs", "rise_m": 0.1,
    ...}`` builds one (its keys are the class's fields; tuples may come as lists). A clear ``ValueError`` otherwise."""
    if isinstance(spec, Terrain) and not isinstance(spec, Mapping):
        return spec
    if not isinstance(spec, Mapping):
        raise ValueError(f"terrain must be a controllers.terrain.Terrain or a dict with a 'kind' of {sorted(kinds)}, "
                         f"got {spec!r}")
    fields = dict(spec)
    kind = fields.pop("kind", None)
    if kind not in kinds:
        raise ValueError(f"terrain kind must be one of {sorted(kinds)}, got {kind!r}")
    cls = kinds[kind]
    allowed = [f for f in cls.__dataclass_fields__ if not f.startswith("_")]
    unknown = sorted(set(fields) - set(allowed))
    if unknown:
        raise ValueError(f"unknown {kind} terrain fields {unknown}; {kind} takes {allowed}")
    for key, value in fields.items():
        if key == "parts" and isinstance(value, list):  # a composite's parts: dicts, kept as they are
            fields[key] = tuple(value)
        elif isinstance(value, list):
            fields[key] = tuple(tuple(v) if isinstance(v, list) else v for v in value)
    return cls(**fields)


def describe_terrain(terrain: Terrain, kinds: Mapping[str, type]) -> dict[str, Any]:
    """The terrain as the dict :func:`build_terrain` takes (for JSON outputs): its kind and its public fields."""
    kind = next((k for k, c in kinds.items() if isinstance(terrain, c)), type(terrain).__name__)
    fields = getattr(terrain, "__dataclass_fields__", {})
    return {"kind": kind, **{f: getattr(terrain, f) for f in fields if not f.startswith("_")}}
