"""The robots: one :class:`~controllers.robots.spec.RobotSpec` per file, looked up by name."""

from controllers.robots.anymal_b import ANYMAL_B
from controllers.robots.anymal_c import ANYMAL_C
from controllers.robots.spec import FootContact, RobotSpec, gain_scale

ROBOTS: dict[str, RobotSpec] = {spec.name: spec for spec in (ANYMAL_B, ANYMAL_C)}
"""Every robot by name; ``anymal_b`` is the default."""

DEFAULT_ROBOT = "anymal_b"


def robot_spec(name: str | RobotSpec = DEFAULT_ROBOT) -> RobotSpec:
    """The spec of robot ``name`` (a spec passes through); ``ValueError`` naming the accepted names otherwise."""
    if isinstance(name, RobotSpec):
        return name
    try:
        return ROBOTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown robot {name!r}; expected one of {sorted(ROBOTS)}") from None


__all__ = ["ANYMAL_B", "ANYMAL_C", "DEFAULT_ROBOT", "ROBOTS", "FootContact", "RobotSpec", "gain_scale", "robot_spec"]
