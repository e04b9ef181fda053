"""Every whole-body controller by name: ``pc`` (the paper's impedance + QP controller) and ``hqp`` (its baseline).

Nothing outside this file compares a controller's name; the CLI, the envs, the envelope and the bench read an entry.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from controllers.contracts import Controller
from controllers.dynamics.model import RobotModel
from controllers.robots import DEFAULT_ROBOT
from controllers.wbc.config import ControllerConfig
from controllers.wbc.hqp import HQPConfig, HQPController
from controllers.wbc.pc import ImpedanceQPController

REGULARISERS = {
    "default": "this project's: ε‖N_A τ‖² plus a load-weighted penalty on tangential contact forces (QPConfig)",
    "paper": "the paper's minimum torque (33) alone: ε‖N_A τ‖² (QPConfig.tangential_weight = 0)",
}
"""The proposed controller's QP regularisers (its internal contact forces): ``--regulariser``."""


@dataclass(frozen=True)
class ControllerEntry:
    """One controller.

    Attributes:
        name: ``--controller``'s value.
        label: how reports name it.
        config_class: its configuration dataclass.
        default_config: the configuration of a robot (ANYmal B: the class defaults, the paper's).
        build: ``(config, robot) -> controller``.
        with_mu: the configuration told another friction coefficient [-].
        with_regulariser: the configuration with a regulariser of :data:`REGULARISERS` (None: only ``default``).
        regulariser_label: what picks the internal contact forces when no regulariser applies.
        proposed: the paper's proposed controller (its experiments' claims: the regularisers, the pyramid variants,
            the force estimate F̂ = Kd·e and compensation (29)); else a baseline.
    """

    name: str
    label: str
    config_class: type
    default_config: Callable[[RobotModel], Any]
    build: Callable[[Any, RobotModel], Controller]
    with_mu: Callable[[Any, float], Any]
    with_regulariser: Callable[[Any, str], Any] | None = None
    regulariser_label: str = ""
    proposed: bool = False

    def make(self, robot: RobotModel, config: Any = None, mu: float | None = None, regulariser: str = "default"
             ) -> Controller:
        """The controller of ``robot`` with ``config`` (None: the robot's default), told ``mu`` (None: the config's),
        with ``regulariser``; ``ValueError`` for a config of another controller or a regulariser it lacks."""
        if config is not None and not isinstance(config, self.config_class):
            raise ValueError(f"controller {self.name!r} needs a {self.config_class.__name__}, got "
                             f"{type(config).__name__}")
        check_regulariser(self, regulariser)
        config = self.default_config(robot) if config is None else config
        if mu is not None:
            config = self.with_mu(config, mu)
        if self.with_regulariser is not None:
            config = self.with_regulariser(config, regulariser)
        return self.build(config, robot)


def _pc_default(robot: RobotModel) -> ControllerConfig:
    """The defaults (ANYmal B's, the paper's), the impedance gains scaled by the robot's mass (the RobotSpec gain rule)
    and its torque limit for another robot."""
    return ControllerConfig() if robot.spec.name == DEFAULT_ROBOT else ControllerConfig.for_robot(robot)


def _hqp_default(robot: RobotModel) -> HQPConfig:
    """The defaults with the robot's torque limit."""
    return HQPConfig() if robot.spec.name == DEFAULT_ROBOT else HQPConfig(torque_limit_Nm=robot.spec.torque_limit_Nm)


def _pc_regulariser(config: ControllerConfig, regulariser: str) -> ControllerConfig:
    if regulariser == "paper":
        return dataclasses.replace(config, qp=dataclasses.replace(config.qp, tangential_weight=0.0))
    return config


CONTROLLERS: dict[str, ControllerEntry] = {
    "pc": ControllerEntry(
        "pc", "P.C.", ControllerConfig, _pc_default, lambda c, robot: ImpedanceQPController(c, robot),
        lambda c, mu: dataclasses.replace(c, qp=dataclasses.replace(c.qp, mu=mu)), _pc_regulariser, proposed=True),
    "hqp": ControllerEntry(
        "hqp", "HQP", HQPConfig, _hqp_default, lambda c, robot: HQPController(c, robot),
        lambda c, mu: dataclasses.replace(c, mu=mu), regulariser_label="hqp"),
}
"""pc: the proposed impedance + QP controller; hqp: the hierarchical-QP baseline."""
DEFAULT_CONTROLLER = "pc"


def controller_entry(name: str | ControllerEntry) -> ControllerEntry:
    """The entry of controller ``name`` (an entry passes through); ``ValueError`` naming the controllers."""
    if isinstance(name, ControllerEntry):
        return name
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown controller {name!r}; expected one of {tuple(CONTROLLERS)}") from None


def check_regulariser(entry: ControllerEntry, regulariser: str) -> None:
    """``ValueError`` for an unknown regulariser, or one other than ``default`` on a controller without them."""
    if regulariser not in REGULARISERS:
        raise ValueError(f"regulariser must be one of {tuple(REGULARISERS)}, got {regulariser!r}")
    if regulariser != "default" and entry.with_regulariser is None:
        raise ValueError(f"the {regulariser!r} regulariser is the proposed controller's ({DEFAULT_CONTROLLER}); the "
                         f"{entry.label} baseline's last level has its own ({entry.config_class.__name__})")
