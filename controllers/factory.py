"""The one factory of a controller and a gait from (robot, gait, terrain, settings).

The CLI's experiments, the residual env, the envelope and the bench all build through these two functions, so a
controller or a gait is made the same way everywhere: the controller's default configuration for the robot, then the
gait's rule (:attr:`controllers.gaits.registry.GaitEntry.controller_rule`), then the μ and the regulariser.
"""

from __future__ import annotations

from typing import Any

from controllers.contracts import Controller, Gait
from controllers.dynamics.model import RobotModel
from controllers.gaits.registry import Command, gait_entry
from controllers.terrain import Terrain
from controllers.wbc.registry import DEFAULT_CONTROLLER, controller_entry


def controller_config(robot: RobotModel, controller: str = DEFAULT_CONTROLLER, gait: str = "walk") -> Any:
    """The configuration ``controller`` runs ``gait`` with on ``robot``: its default for the robot, then the gait's
    rule (the trot raises the torso's vertical gains)."""
    return gait_entry(gait).controller_rule(controller_entry(controller).default_config(robot))


def make_controller(robot: RobotModel, controller: str = DEFAULT_CONTROLLER, gait: str = "walk",
                    mu: float | None = None, regulariser: str = "default", config: Any = None) -> Controller:
    """The controller ``controller`` (``pc`` or ``hqp``) of ``robot`` for ``gait``, told friction coefficient ``mu``
    [-] (None: the configuration's), with QP regulariser ``regulariser``. ``config`` replaces the configuration of
    :func:`controller_config` (it must be the controller's own class)."""
    entry = controller_entry(controller)
    if config is None:
        config = controller_config(robot, entry.name, gait)
    return entry.make(robot, config, mu, regulariser)


def make_gait(robot: RobotModel, gait: str, command: Command = (0.0, 0.0, 0.0), terrain: Terrain | None = None,
              beyond_envelope: bool = False, **changes: Any) -> Gait:
    """The gait ``gait`` of ``robot`` at ``command`` ((vx [m/s], vy [m/s], yaw rate [rad/s]), heading frame) on
    ``terrain``; a command outside the gait's measured envelope is refused unless ``beyond_envelope``. ``changes``:
    further fields of the gait's configuration."""
    return gait_entry(gait).make(robot, command, terrain, beyond_envelope, **changes)
