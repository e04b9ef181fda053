"""The protocols a controller and a gait satisfy (what the control loop and the envs rely on)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from controllers.reference import Reference
    from controllers.state import RobotState
    from controllers.wbc.pc import ControlOutput


class Controller(Protocol):
    """What a control loop needs of a controller (``ImpedanceQPController`` and the HQP baseline)."""

    qp_failures: int

    def compute(self, state: RobotState, reference: Reference) -> ControlOutput: ...

    def reset(self) -> None: ...


class Gait(Protocol):
    """A contact schedule with its references: stand and static walk implement it (a trot will)."""

    def reset(self, state: RobotState) -> None:
        """Plan from the robot's state (at the start of a run)."""
        ...

    def reference(self, t: float, state: RobotState | None = None) -> Reference:
        """The :class:`~controllers.reference.Reference` at simulated time ``t`` [s]."""
        ...
