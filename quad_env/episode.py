"""The one episode runner: a :class:`quad_env.loop.ControlLoop` ticked until the episode ends, with one odometry and
one rule for how it ends.

Every loop over control ticks runs through :class:`Episode`: the standalone driver (:mod:`quad_env.eval.driver`), the
envelope's analytic rows (:mod:`quad_env.eval.envelope.rollout`), the benchmark's recorded walk
(:mod:`quad_env.eval.bench`) and the residual env's policy step (:mod:`quad_env.envs.residual_env`, 8 ticks a step).
The envelope's policy rows step the residual env, so they end by the same rule. What ends an episode, in this order
at a tick:

1. the controller raised (a degenerate stance after a fall began; only where ``controller_errors_end`` is set): a
   fall at the simulation's time, the error kept (``error``);
2. the physics diverged (``diverged``, the env truncates; not a fall);
3. the QP failed ``qp_loss_limit`` ticks in a row (:class:`quad_env.odometry.QPLossRule`; 0: never): the controller has
   lost the robot, a fall (``lost_control``);
4. the robot fell (the env's fall thresholds; ``fell``) or the env's own time limit truncated the episode
   (``time_limit_reached``; not a fall by itself; both where they come at one tick).

The odometry (:class:`quad_env.odometry.Odometer`: mean velocity in the heading frame, the yaw unwrapped) is fed every
tick from tick ``odometry_start`` on, with the simulator's state (where the controller reads an estimate, too).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_env.loop import ControlLoop, Tick
from quad_env.odometry import Odometer, QPLossRule

CONTROLLER_ERRORS = (ValueError, np.linalg.LinAlgError, FloatingPointError)
"""What a controller raises when it gives up mid-run (where the caller counts that as a fall)."""


@dataclass
class Outcome:
    """How an episode ended (all False / None while it runs)."""

    fell: bool = False
    """The robot fell: the env's fall thresholds, a lost controller or a controller error."""
    fall_time_s: float | None = None
    diverged: bool = False
    time_limit_reached: bool = False
    lost_control: bool = False
    error: str | None = None
    end_time_s: float | None = None
    """Simulated time [s] at which the episode ended, for any of the reasons above."""

    @property
    def ended(self) -> bool:
        return self.end_time_s is not None


def _through_step(applied: Any) -> tuple[bool, bool, float, bool]:
    """(terminated, truncated, time [s], diverged) of a Gymnasium step tuple (``env.step``)."""
    _, _, terminated, truncated, info = applied
    return terminated, truncated, info["time_s"], info["diverged"]


class Episode:
    """One episode of ``loop``: ticks, its odometry, its QP-loss rule and how it ended (:attr:`outcome`).

    Args:
        loop: the control loop (reset by :meth:`reset`).
        apply: how a tick's torques reach the physics: the wrapped env's ``step`` of a normalised action
            (:meth:`through_env`) or the torque env's ``apply_torques`` (:meth:`in_place`).
        sim: the simulation (its time and divergence flag).
        qp_loss_limit: consecutive QP fallbacks that end the episode as a fall (0: never).
        odometry_start: the tick from which the odometer measures (None: no odometry).
        controller_errors_end: a :data:`CONTROLLER_ERRORS` raised by the controller ends the episode as a fall
            (False: it propagates).
    """

    def __init__(self, loop: ControlLoop, apply: Callable[[np.ndarray], Any], sim, *, step_tuple: bool,
                 qp_loss_limit: int = 0, odometry_start: int | None = None,
                 controller_errors_end: bool = False) -> None:
        self.loop = loop
        self.apply = apply
        self.sim = sim
        self.step_tuple = step_tuple
        self.qp_loss = QPLossRule(qp_loss_limit)
        self.odometer = Odometer(odometry_start) if odometry_start is not None else None
        self.controller_errors_end = controller_errors_end
        self.outcome = Outcome()
        self.ticks = 0

    @classmethod
    def through_env(cls, env, controller, gait, estimator=None, **options: Any) -> Episode:
        """An episode whose torques go through ``env.step`` (its wrappers: the time limit), as an agent's would;
        ``estimator``: the controller reads that :class:`quad_env.estimated_state.EstimatedState` (None: the
        simulator's state)."""
        base = env.unwrapped
        limit = base.scenario.motor_torque_limit_Nm

        def apply(tau):
            return env.step((tau / limit).astype(np.float32))

        return cls(ControlLoop(base, controller, gait, estimator=estimator), apply, base.sim, step_tuple=True,
                   **options)

    @classmethod
    def in_place(cls, torque_env, loop: ControlLoop, **options: Any) -> Episode:
        """An episode stepping the torque env's physics in place (:meth:`AnymalTorqueEnv.apply_torques`: the same
        rounding and clipping as its ``step``, no observation): the residual env's."""
        return cls(loop, torque_env.apply_torques, torque_env.sim, step_tuple=False, **options)

    def reset(self):
        """Reset the controller and plan the gait from the env's current state (after the env's reset)."""
        return self.loop.reset()

    def tick(self) -> Tick | None:
        """One control tick; the tick (None where the controller raised and that ended the episode). Sets
        :attr:`outcome` when this tick ended the episode."""
        try:
            tick = self.loop.tick(self.apply)
        except CONTROLLER_ERRORS as exc:
            if not self.controller_errors_end:
                raise
            t = float(self.sim.time)
            self._end(t, fell=True, error=f"{type(exc).__name__}: {exc}")
            return None
        if self.odometer is not None:  # measured on the simulator's state, also where the controller reads an estimate
            state = tick.state if self.loop.estimator is None else self.sim.robot_state()
            self.odometer.update(self.ticks, state.t, state.q)
        self.ticks += 1
        if self.step_tuple:
            terminated, truncated, t, diverged = _through_step(tick.applied)
        else:
            terminated, truncated = tick.applied
            t, diverged = None, bool(self.sim.diverged)
        lost = self.qp_loss.update(tick.output.qp_failed)
        if truncated and diverged:
            self._end(self._time(t), diverged=True)
        elif lost:
            self._end(self._time(t), fell=True, lost_control=True)
        elif terminated or truncated:
            self._end(self._time(t), fell=bool(terminated), time_limit_reached=bool(truncated))
        return tick

    def _time(self, t: float | None) -> float:
        return float(self.sim.time if t is None else t)

    def _end(self, t: float, **fields: Any) -> None:
        o = self.outcome
        for name, value in fields.items():
            setattr(o, name, value)
        o.end_time_s = t
        if o.fell:
            o.fall_time_s = t

    def run(self, n_ticks: int, each: Callable[[Tick], None] | None = None) -> Outcome:
        """Tick until ``n_ticks`` ticks ran or the episode ended; ``each`` sees every tick that ran."""
        for _ in range(n_ticks):
            tick = self.tick()
            if tick is not None and each is not None:
                each(tick)
            if self.outcome.ended:
                break
        return self.outcome

    def mean_velocity(self) -> list[float]:
        """(vx [m/s], vy [m/s], yaw rate [rad/s]) in the heading frame of the odometry's start tick."""
        if self.odometer is None:
            raise ValueError("this episode has no odometry: give odometry_start")
        return self.odometer.mean_velocity()

    def mean_heading_velocity(self) -> list[float]:
        """(vx [m/s], vy [m/s], yaw rate [rad/s]) in the heading frame of each instant, from the odometry's start tick
        (:meth:`quad_env.odometry.Odometer.mean_heading_velocity`)."""
        if self.odometer is None:
            raise ValueError("this episode has no odometry: give odometry_start")
        return self.odometer.mean_heading_velocity()
