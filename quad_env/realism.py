"""What the controller knows of the robot: the simulator's exact state, or the robot's own estimate.

=============  ===========================================================================================
preset         the controller and the gait read
=============  ===========================================================================================
``ideal``      the simulator's exact base pose and twist and joint states (the default; every published
               figure of this project before issue 41)
``estimated``  the contact-aided EKF on the simulated IMU, encoders and joint torques
               (:class:`quad_env.estimated_state.EstimatedState`, with the terrain map), actuators ideal
=============  ===========================================================================================

Where the controller reads an estimate, every measurement of an experiment (distances, speeds, slips, torso errors)
is still taken on the simulator's state; what the controller itself computes (its disturbance estimate F̂ = Kd e, its
QP) is its own, from the estimate.
"""

from __future__ import annotations

REALISMS = ("ideal", "estimated")
"""The presets, in order of what they add."""
DEFAULT_REALISM = "ideal"


def check_realism(name: str) -> str:
    """``name`` if it is a preset, else ``ValueError`` naming it and the presets."""
    if name not in REALISMS:
        raise ValueError(f"realism must be one of {REALISMS}, got {name!r}")
    return name
