"""The command a learning env asks for: a velocity task's (vx, vy, yaw rate), resampled every few seconds, or the
fixed forward speed of the other tasks. Draws come from the env's generator."""

from __future__ import annotations

import numpy as np

from quad_env.envs.tasks import Task, sample_velocity_command


class CommandSchedule:
    """(vx [m/s], vy [m/s], yaw rate [rad/s]) in the heading frame over an episode of ``task``."""

    def __init__(self, task: Task) -> None:
        self.task = task
        self.command = np.zeros(3)
        self._next_s = np.inf

    def reset(self, rng: np.random.Generator, forward_mps: float) -> np.ndarray:
        """The episode's first command: a drawn one for a velocity task, else (``forward_mps``, 0, 0)."""
        if self.task.velocity:
            self.command = np.array(sample_velocity_command(self.task, rng))
            self._next_s = self.task.command_resample_s
        else:
            self.command = np.array([forward_mps, 0.0, 0.0])
            self._next_s = np.inf
        return self.command

    def update(self, t_since_reset_s: float, rng: np.random.Generator) -> bool:
        """Draw the next command when its time has come; whether it changed."""
        if t_since_reset_s + 1e-9 < self._next_s:
            return False
        self.command = np.array(sample_velocity_command(self.task, rng))
        self._next_s += self.task.command_resample_s
        return True
