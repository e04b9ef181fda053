"""Leg names and joint names of ANYmal in the controller's (Pinocchio) order.

Every other module refers to legs by name; the only place where a leg becomes an index is
:func:`leg_index`. The controller's joint order is LF, LH, RF, RH with HAA, HFE, KFE per leg,
which is the order Pinocchio gives when it parses the ANYmal URDF.
"""

from __future__ import annotations

LEGS: tuple[str, ...] = ("LF", "LH", "RF", "RH")
"""Leg names in the controller's order (left-front, left-hind, right-front, right-hind)."""

JOINTS_PER_LEG: tuple[str, ...] = ("HAA", "HFE", "KFE")
"""Hip abduction/adduction, hip flexion/extension, knee flexion/extension."""

JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in LEGS for j in JOINTS_PER_LEG)
"""The 12 actuated joints in the controller's order."""

NOMINAL_JOINT_POSITIONS: dict[str, tuple[float, float, float]] = {
    "LF": (0.0, 0.743, -0.988),
    "LH": (0.0, -0.743, 0.988),
    "RF": (0.0, 0.743, -0.988),
    "RH": (0.0, -0.743, 0.988),
}
"""Nominal standing posture [rad] (HAA, HFE, KFE) per leg: knees pointing inwards ("X" stance), each
foot's contact point straight below its HFE axis with the base 0.48 m above the ground (solved from the
URDF's kinematics). Feet under the hips leave the legs the same reach forwards and backwards when
walking; the common (±0.4, ∓0.8) posture puts the feet 12 cm outside the hips and the front legs near
full extension at long steps (measured: Λc grows and the QP saturates the torques at touchdown)."""


def leg_index(leg: str) -> int:
    """Index of ``leg`` in :data:`LEGS`; raises ``ValueError`` naming the valid legs."""
    try:
        return LEGS.index(leg)
    except ValueError:
        raise ValueError(f"unknown leg {leg!r}; expected one of {LEGS}") from None


def nominal_joint_vector() -> list[float]:
    """The 12 nominal joint positions [rad] in :data:`JOINT_NAMES` order."""
    return [angle for leg in LEGS for angle in NOMINAL_JOINT_POSITIONS[leg]]
