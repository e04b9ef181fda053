"""Leg names and joint names in the controller's (Pinocchio) order, of the default robot (ANYmal B).

Every robot's own names live in its :class:`~controllers.robots.RobotSpec`; these are the default's, for the
modules and users that name legs (ANYmal B and C share them). The only place where a leg becomes an index is
:func:`leg_index`.
"""

from __future__ import annotations

from controllers.robots import ANYMAL_B

LEGS: tuple[str, ...] = ANYMAL_B.legs
"""Leg names in the controller's order (left-front, left-hind, right-front, right-hind)."""

JOINTS_PER_LEG: tuple[str, ...] = ANYMAL_B.joints_per_leg
"""Hip abduction/adduction, hip flexion/extension, knee flexion/extension."""

JOINT_NAMES: tuple[str, ...] = ANYMAL_B.joint_names
"""The 12 actuated joints in the controller's order."""


def leg_index(leg: str, legs: tuple[str, ...] = LEGS) -> int:
    """Index of ``leg`` in ``legs``; raises ``ValueError`` naming the valid legs."""
    try:
        return legs.index(leg)
    except ValueError:
        raise ValueError(f"unknown leg {leg!r}; expected one of {legs}") from None


def nominal_joint_vector() -> list[float]:
    """The default robot's nominal joint positions [rad] in :data:`JOINT_NAMES` order."""
    return ANYMAL_B.nominal_joint_vector()
