"""Every gait by name: what the CLI, the envs, the envelope, the bench and training need to know of a gait.

A gait is its own file(s) (a class with ``reset``/``reference``/``phase``, a config, a command envelope) plus one
:class:`GaitEntry` here; nothing outside this folder compares a gait's name. Tests (and users) add a gait with
:func:`register_gait`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from controllers.contracts import Gait
from controllers.dynamics.model import RobotModel
from controllers.gaits.commands import CommandEnvelope
from controllers.gaits.stand import StandConfig, StandGait
from controllers.gaits.static_walk import WALK_ENVELOPE, StaticWalkGait, WalkConfig
from controllers.gaits.trot import TROT_ENVELOPE, TrotConfig, TrotGait, trot_controller_config
from controllers.terrain import Terrain
from controllers.wbc.config import ControllerConfig
from controllers.wbc.hqp import HQPConfig

Command = tuple[float, float, float]
"""(vx [m/s], vy [m/s], yaw rate [rad/s]) in the heading frame."""


def _same(config: Any) -> Any:
    return config


@dataclass(frozen=True)
class GaitEntry:
    """One gait.

    Attributes:
        name: the gait's name (``--gait``, ``gait=`` of the residual env).
        config_class: its configuration dataclass (fields ``vx_mps``, ``vy_mps``, ``yaw_rate_radps``,
            ``beyond_envelope``, ``start_s`` where it takes a command).
        build: ``(robot, config, terrain) -> gait``.
        envelope: the commands it was measured to hold (None: it takes no command).
        nominal_command: its command where the command is not the swept quantity (the envelope sweep).
        cycle_s: one cycle [s]: the window a random-phase push starts in.
        command_axes: 1: forward speed only (the residual env's observation and ``command`` option); 3: (vx, vy, yaw
            rate).
        tracks_velocity_commands: it can run the velocity tasks (commands up to 1 m/s, resampled).
        controller_rule: the controller configuration for this gait from a robot's default (a ``ControllerConfig``
            or an ``HQPConfig``; by type, never by a controller's name).
        lost_after_qp_failures: the residual env's episode ends as a fall after this many consecutive QP fallbacks
            (0: never).
        action_table: the residual env's default action table (:mod:`quad_env.envs.residual_actions`), or None
            for a gait the residual env cannot run.
        label: how plots and reports name it.
    """

    name: str
    config_class: type
    build: Callable[[RobotModel, Any, Terrain | None], Gait]
    envelope: CommandEnvelope | None
    nominal_command: Command
    cycle_s: float
    command_axes: int = 3
    tracks_velocity_commands: bool = False
    controller_rule: Callable[[Any], Any] = _same
    lost_after_qp_failures: int = 0
    action_table: str | None = None
    label: str = ""

    def config(self, command: Command = (0.0, 0.0, 0.0), beyond_envelope: bool = False, **changes: Any) -> Any:
        """The gait's configuration at ``command`` (a gait without an envelope takes none), with further fields."""
        if self.envelope is None:
            if any(command):
                raise ValueError(f"the {self.name} gait takes no command, got {tuple(command)}")
            return self.config_class(**changes)
        vx, vy, wz = (float(c) for c in command)
        return self.config_class(vx_mps=vx, vy_mps=vy, yaw_rate_radps=wz, beyond_envelope=beyond_envelope, **changes)

    def make(self, robot: RobotModel, command: Command = (0.0, 0.0, 0.0), terrain: Terrain | None = None,
             beyond_envelope: bool = False, **changes: Any) -> Gait:
        """The gait of ``robot`` at ``command`` on ``terrain``, refusing a command outside its envelope unless
        ``beyond_envelope`` (the sweeps that measure how far it goes); ``changes``: further config fields."""
        return self.build(robot, self.config(command, beyond_envelope, **changes), terrain)

    @property
    def start_s(self) -> float:
        """Time after a reset at which the gait starts moving (it stands before) [s]."""
        return float(getattr(self.config_class(), "start_s", 0.0))


def _trot_rule(config: Any) -> Any:
    """The trot's gains: the P.C. with the torso's vertical gains raised (``trot_controller_config``), the HQP with its
    swing level above the torso's."""
    if isinstance(config, ControllerConfig):
        return trot_controller_config(config)
    if isinstance(config, HQPConfig):
        return dataclasses.replace(config, swing_above_torso=True)
    raise TypeError(f"no trot rule for a {type(config).__name__}")


GAITS: dict[str, GaitEntry] = {}
"""Every gait by name, in registration order."""
DEFAULT_GAIT = "walk"
"""The static walk: the paper's gait, and the default of ``--gait`` and of the residual env."""


def register_gait(entry: GaitEntry) -> GaitEntry:
    """Add ``entry`` (``ValueError`` if its name is taken); returns it."""
    if entry.name in GAITS:
        raise ValueError(f"a gait named {entry.name!r} is registered already")
    GAITS[entry.name] = entry
    return entry


def unregister_gait(name: str) -> None:
    """Remove gait ``name`` (a test's throwaway gait)."""
    GAITS.pop(name, None)


def gait_entry(name: str | GaitEntry) -> GaitEntry:
    """The entry of gait ``name`` (an entry passes through); ``ValueError`` naming the registered gaits."""
    if isinstance(name, GaitEntry):
        return name
    try:
        return GAITS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown gait {name!r}; expected one of {list(GAITS)}") from None


def walking_gaits() -> tuple[str, ...]:
    """The gaits that take a command (``--gait``'s choices)."""
    return tuple(name for name, e in GAITS.items() if e.envelope is not None)


register_gait(GaitEntry("stand", StandConfig, lambda robot, c, terrain: StandGait(robot, c, terrain=terrain),
                        envelope=None, nominal_command=(0.0, 0.0, 0.0), cycle_s=1.0, label="Stand"))
register_gait(GaitEntry("walk", WalkConfig, lambda robot, c, terrain: StaticWalkGait(robot, c, terrain=terrain),
                        envelope=WALK_ENVELOPE, nominal_command=(0.1, 0.0, 0.0), cycle_s=3.2, command_axes=1,
                        action_table="walk", label="Static walk"))
register_gait(GaitEntry("trot", TrotConfig, lambda robot, c, terrain: TrotGait(robot, c, terrain=terrain),
                        envelope=TROT_ENVELOPE, nominal_command=(0.5, 0.0, 0.0), cycle_s=0.6,
                        tracks_velocity_commands=True, controller_rule=_trot_rule, lost_after_qp_failures=40,
                        action_table="trot", label="Trot"))
