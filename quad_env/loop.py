"""The one control loop: state → reference → torques → physics, one 400 Hz tick at a time.

Every tick loop runs :class:`ControlLoop` through the one episode runner, :class:`quad_env.episode.Episode` (the
driver, the envelope's rollouts, the benchmark, the residual env's policy step of 8 ticks); they differ only in how the
torques reach the physics (``apply``): through the Gymnasium env's ``step`` (its wrappers, observation and info) or
straight into the simulation (:meth:`quad_env.envs.torque_env.AnymalTorqueEnv.apply_torques`, the same rounding and
clipping, no observation).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

from controllers.contracts import Controller, Gait
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.terrain.friction import check_friction_holds
from controllers.wbc.pc import ControlOutput


class StateSource(Protocol):
    """Where the loop reads the robot's state: the torque env (:meth:`robot_state`, Pinocchio conventions)."""

    def robot_state(self) -> RobotState: ...


class Tick(NamedTuple):
    """One tick of the loop: the state it read, the reference the gait gave, the controller's output, and what
    ``apply`` returned (the env's step tuple, or the simulation's (terminated, truncated))."""

    state: RobotState
    reference: Reference
    output: ControlOutput
    applied: Any


class ControlLoop:
    """A controller, a gait and a state source, stepped together.

    Args:
        source: the unwrapped torque env (its ``robot_state``).
        controller: the proposed controller or the HQP (``compute``, ``reset``).
        gait: a :class:`controllers.contracts.Gait`.
        adjust: optional map of each tick's reference before the controller sees it (a residual policy's
            torso offsets); None leaves it as the gait gave it.
        estimator: optional :class:`quad_env.estimated_state.EstimatedState`: the gait and the controller then read
            its estimate (the robot's own sensors) instead of the simulator's state, and it is fed after every tick's
            physics with the torques and the gait's stance flags; None: the simulator's state (``ideal``).
    """

    def __init__(self, source: StateSource, controller: Controller, gait: Gait,
                 adjust: Callable[[Reference], Reference] | None = None, estimator=None) -> None:
        self.source = source
        self.controller = controller
        self.gait = gait
        self.adjust = adjust
        self.estimator = estimator
        self.check_friction()

    def check_friction(self) -> None:
        """Refuse a height field steeper than the controller's μ can hold (``ValueError`` naming its amplitude; see
        :mod:`controllers.terrain.friction`). Called at construction and at every reset (a task may draw a new
        terrain)."""
        scenario = getattr(self.source, "scenario", None)
        config = getattr(self.controller, "config", None)
        mu = getattr(getattr(config, "qp", config), "mu", None)
        if scenario is not None and mu is not None:
            check_friction_holds(scenario.ground, mu)

    def reset(self) -> RobotState:
        """Reset the controller and plan the gait from the current state (after the env's reset)."""
        self.check_friction()
        self.controller.reset()
        state = self.source.robot_state() if self.estimator is None else self.estimator.reset()
        self.gait.reset(state)
        return state

    def tick(self, apply: Callable[[Any], Any]) -> Tick:
        """Read the state, get the reference, compute the torques and hand them to ``apply`` (physics)."""
        estimator = self.estimator
        state = self.source.robot_state() if estimator is None else estimator.state
        ref = self.gait.reference(state.t, state)
        if self.adjust is not None:
            ref = self.adjust(ref)
        out = self.controller.compute(state, ref)
        applied = apply(out.tau)
        if estimator is not None:
            estimator.update(out.tau, ref.stance)
        return tuple.__new__(Tick, (state, ref, out, applied))  # no keyword handling: 0.16 µs, not 0.5
