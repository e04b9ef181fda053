"""A terrain from its description: a :class:`~controllers.terrain.base.Terrain`, or a dict naming its kind and fields
(what ``ScenarioConfig(terrain=...)`` and ``gym.make(..., scenario={"terrain": {...}})`` take)."""

from __future__ import annotations

from typing import Any

from controllers.terrain.base import Terrain
from controllers.terrain.composite import Composite
from controllers.terrain.kinds import LEAF_KINDS, build_terrain, describe_terrain

KINDS = {**LEAF_KINDS, "composite": Composite}
"""The terrain kinds a dict may name, and the class its other keys configure."""


def make_terrain(spec: Any) -> Terrain:
    """``spec`` as a terrain: a Terrain is returned as it is; ``{"kind": "stairs", "rise_m": 0.1, ...}`` builds one
    (its keys are the class's fields; tuples may come as lists). A clear ``ValueError`` otherwise."""
    return build_terrain(spec, KINDS)


def describe(terrain: Terrain) -> dict[str, Any]:
    """The terrain as the dict :func:`make_terrain` takes (for JSON outputs)."""
    described = describe_terrain(terrain, KINDS)
    if isinstance(terrain, Composite):
        described["parts"] = terrain.describe_parts()
    return described
