"""A sequence of gaits in one run: stand, static walk and trot phases, switched only where every foot is down.

Each phase names a gait, how long it lasts and its command. A phase's gait is made and reset from the measured
state when the phase begins, so it plans from where the feet and the torso are. A phase ends at the first tick
after its duration at which its gait can hand over:

* stand: at once;
* static walk: once its four feet have been down for its load ramp (``WalkConfig.load_s``) after the last
  touchdown (inside a shift phase);
* trot: :meth:`controllers.gaits.trot.TrotGait.stop` is called ``stop_s`` before the phase's end (the command ramps to
  zero), and the phase ends when the trot has stopped back to a stand (:attr:`~controllers.gaits.trot.TrotGait.stopped`).

The last phase runs on after its duration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from controllers.dynamics.model import RobotModel
from controllers.gaits.stand import StandGait
from controllers.gaits.static_walk import StaticWalkGait, WalkConfig
from controllers.gaits.trot import TrotConfig, TrotGait
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.terrain import Terrain

GAIT_NAMES = ("stand", "walk", "trot")


@dataclass(frozen=True)
class Phase:
    """One phase of a :class:`GaitSchedule`.

    Attributes:
        gait: ``"stand"``, ``"walk"`` (the static walk) or ``"trot"``.
        duration_s: how long the phase lasts before it hands over (at its gait's next safe tick) [s].
        vx_mps, vy_mps, yaw_rate_radps: the command (heading frame) of a walk or trot phase, within that gait's
            measured envelope [m/s, rad/s].
    """

    gait: str
    duration_s: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    yaw_rate_radps: float = 0.0

    def __post_init__(self) -> None:
        if self.gait not in GAIT_NAMES:
            raise ValueError(f"phase gait must be one of {GAIT_NAMES}, got {self.gait!r}")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"phase duration_s must be a finite number > 0 s, got {self.duration_s}")
        if self.gait == "stand" and (self.vx_mps, self.vy_mps, self.yaw_rate_radps) != (0.0, 0.0, 0.0):
            raise ValueError(f"a stand phase takes no command, got ({self.vx_mps}, {self.vy_mps}, {self.yaw_rate_radps})")
        self.config()  # a walk or trot command outside its envelope, or NaN: ValueError now, not mid-run

    def config(self) -> WalkConfig | TrotConfig | None:
        """The gait's configuration (None for a stand)."""
        command = {"vx_mps": self.vx_mps, "vy_mps": self.vy_mps, "yaw_rate_radps": self.yaw_rate_radps}
        if self.gait == "walk":
            return WalkConfig(**command)
        if self.gait == "trot":
            return TrotConfig(**command)
        return None


@dataclass(frozen=True)
class Switch:
    """A hand-over: when it happened [s] and from which phase to which (indices into the schedule's phases)."""

    t: float
    from_phase: int
    to_phase: int


class GaitSchedule:
    """The phases in order (a :class:`controllers.contracts.Gait`); see the module docstring.

    Attributes:
        switches: the hand-overs so far.
        phase_index: the phase now running.
    """

    def __init__(self, robot: RobotModel, phases: Sequence[Phase], terrain: Terrain | None = None,
                 stop_s: float = 1.5) -> None:
        """``stop_s``: how long before a trot phase's end its stop begins [s] (the command's ramp to zero at
        1 m/s² takes up to 1 s, then the pairs land)."""
        if not phases:
            raise ValueError("a gait schedule needs at least one phase")
        if not (math.isfinite(stop_s) and stop_s >= 0):
            raise ValueError(f"stop_s must be a finite number >= 0 s, got {stop_s}")
        self.robot = robot
        self.phases = tuple(phases)
        self.terrain = terrain
        self.stop_s = stop_s
        self.gait = None
        self.phase_index = 0
        self.switches: list[Switch] = []

    def _make(self, phase: Phase):
        if phase.gait == "stand":
            return StandGait(self.robot, terrain=self.terrain)
        if phase.gait == "walk":
            return StaticWalkGait(self.robot, phase.config(), terrain=self.terrain)
        return TrotGait(self.robot, phase.config(), terrain=self.terrain)

    def reset(self, state: RobotState) -> None:
        """Begin the first phase at ``state``."""
        self.phase_index = 0
        self.switches = []
        self._begin(0, state)

    def _begin(self, index: int, state: RobotState) -> None:
        self.phase_index = index
        self._phase_t0 = state.t
        self._all_down_since = state.t  # every foot has been down since then (inf while one swings)
        self.gait = self._make(self.phases[index])
        self.gait.reset(state)

    def reference(self, t: float, state: RobotState | None = None) -> Reference:
        """The running phase's reference at ``t`` [s]; ``state`` (the measured state) is needed to begin a phase."""
        if self.gait is None:
            raise RuntimeError("call reset(state) before reference(t)")
        phase = self.phases[self.phase_index]
        last = self.phase_index == len(self.phases) - 1
        end = self._phase_t0 + phase.duration_s
        if not last and isinstance(self.gait, TrotGait) and t >= end - self.stop_s and not self.gait.stopping:
            self.gait.stop()
        reference = self.gait.reference(t, state)
        if not all(reference.stance):
            self._all_down_since = math.inf
        elif self._all_down_since == math.inf:
            self._all_down_since = t
        if last or t < end or not self._can_hand_over(t, reference):
            return reference
        if state is None:
            raise ValueError("GaitSchedule.reference needs the measured state to begin its next phase")
        self.switches.append(Switch(t=t, from_phase=self.phase_index, to_phase=self.phase_index + 1))
        self._begin(self.phase_index + 1, state)
        return self.gait.reference(t, state)

    def _can_hand_over(self, t: float, reference: Reference) -> bool:
        if isinstance(self.gait, TrotGait):
            return self.gait.stopped
        if isinstance(self.gait, StaticWalkGait):  # four feet down since the last touchdown's load ramp
            return t - self._all_down_since >= self.gait.config.load_s - 1e-9
        return True
