"""Randomised task distributions of the residual env; every number is drawn from the env's generator."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.gaits.trot import TROT_ENVELOPE as E
from quad_env.sim.scene import Push


@dataclass(frozen=True)
class Task:
    """Ranges of one task (units in the names); a range (a, a) fixes the value."""

    payload_kg: tuple[float, float] = (0.0, 0.0)
    floor_mu: tuple[float, float] = (1.0, 1.0)
    command_vx_mps: tuple[float, float] = (0.1, 0.1)
    push_force_N: tuple[float, float] = (0.0, 0.0)
    push_duration_s: tuple[float, float] = (0.2, 0.5)
    pushes_per_episode: int = 0
    slope_deg: tuple[float, float] = (0.0, 0.0)
    episode_s: float = 10.0
    terrain_kinds: tuple[str, ...] = ()
    stairs_rise_m: tuple[float, float] = (0.01, 0.12)
    heightfield_amplitude_m: tuple[float, float] = (0.005, 0.03)
    velocity_commands: bool = False
    command_share: float = 0.8
    command_resample_s: float = 4.0
    zero_command_probability: float = 0.1

    @property
    def velocity(self) -> bool:
        """Whether the task tracks (vx, vy, yaw rate) commands resampled during the episode (needs the trot)."""
        return self.velocity_commands


TASKS: dict[str, Task] = {
    "flat": Task(),
    "payload": Task(payload_kg=(0.0, 15.0)),
    "friction": Task(floor_mu=(0.15, 1.0)),
    "push": Task(push_force_N=(20.0, 60.0), pushes_per_episode=2),
    # Held-out hard task: low friction, heavy unknown payload and pushes.
    "hard": Task(payload_kg=(5.0, 15.0), floor_mu=(0.15, 0.3), push_force_N=(20.0, 50.0), pushes_per_episode=2),
    # Inclines walked uphill; the controller is told the slope normal, not the floor's friction.
    "slope": Task(slope_deg=(0.0, 20.0), floor_mu=(0.6, 1.0)),
    # Stairs (up or down, 1-12 cm risers from 0.6 m ahead) or rough ground (±0.5-3 cm), walked by the terrain-aware
    # static walk; the controller is told the terrain, not the friction.
    "terrain": Task(terrain_kinds=("stairs", "heightfield")),
    # Velocity tracking over the trot: (vx, vy, yaw rate) drawn inside command_share of the trot's measured envelope
    # (controllers.gaits.trot.TROT_ENVELOPE), resampled every command_resample_s.
    "velocity": Task(velocity_commands=True),
    # ... with what the controller is not told: an unknown payload, a slippery floor (the trot told μ 0.5 holds down
    # to μ ≈ 0.35, docs/results/envelope.json) and two pushes of 6-36 N·s.
    "velocity_hard": Task(velocity_commands=True, payload_kg=(0.0, 15.0), floor_mu=(0.25, 0.8),
                          push_force_N=(30.0, 90.0), push_duration_s=(0.2, 0.4), pushes_per_episode=2),
    # Where the analytic trot fails about half the time (0.45 success, 11 falls in 20 held-out episodes, measured):
    # the whole command envelope, a heavier unknown payload (5-20 kg), a floor of μ 0.2-0.5 (told 0.5) and two pushes
    # of 12-56 N·s. velocity_hard leaves it 0.95, no room for a residual to show a gain.
    "velocity_extreme": Task(velocity_commands=True, payload_kg=(5.0, 20.0), floor_mu=(0.2, 0.5),
                             push_force_N=(60.0, 140.0), push_duration_s=(0.2, 0.4), pushes_per_episode=2,
                             command_share=1.0),
    "mixed": Task(payload_kg=(0.0, 15.0), floor_mu=(0.15, 1.0), command_vx_mps=(0.05, 0.1),
                  push_force_N=(0.0, 50.0), pushes_per_episode=1, slope_deg=(0.0, 10.0)),
}


def task_by_name(name: str) -> Task:
    """The named task; raises ``ValueError`` listing the valid names."""
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; expected one of {sorted(TASKS)}") from None


def sample(task: Task, rng: np.random.Generator) -> tuple[dict[str, Any], float]:
    """Draw a scenario (dict of ScenarioConfig fields) and a command speed [m/s] from ``task``."""
    u = lambda r: float(rng.uniform(r[0], r[1])) if r[1] > r[0] else float(r[0])  # noqa: E731
    pushes = []
    for _ in range(task.pushes_per_episode):
        angle = rng.uniform(0.0, 2.0 * math.pi)
        force = u(task.push_force_N)
        start = float(rng.uniform(2.0, max(2.5, task.episode_s - 1.0)))
        pushes.append(Push(start_s=start, duration_s=u(task.push_duration_s),
                           force_N=(force * math.cos(angle), force * math.sin(angle), 0.0)))
    scenario = {"payload_kg": u(task.payload_kg), "floor_mu": u(task.floor_mu), "pushes": tuple(pushes),
                "slope_deg": u(task.slope_deg)}
    command = u(task.command_vx_mps)
    if task.terrain_kinds:  # drawn after everything else: the other tasks' draws are as they were
        kind = task.terrain_kinds[int(rng.integers(len(task.terrain_kinds)))]
        if kind == "stairs":
            scenario["terrain"] = {"kind": "stairs", "rise_m": u(task.stairs_rise_m), "tread_m": 0.3, "n_steps": 6,
                                   "direction": "up" if rng.uniform() < 0.5 else "down", "start_x_m": 0.6}
        else:
            scenario["terrain"] = {"kind": "heightfield", "amplitude_m": u(task.heightfield_amplitude_m),
                                   "wavelength_m": 1.0, "seed": int(rng.integers(2**31))}
    return scenario, command


def sample_velocity_command(task: Task, rng: np.random.Generator) -> tuple[float, float, float]:
    """A (vx [m/s], vy [m/s], yaw rate [rad/s]) command of a velocity task: zero with probability
    ``zero_command_probability``, else uniform in the box of the trot envelope's corners, scaled back onto
    ``command_share`` of the envelope's diamond where it lies outside (:class:`controllers.gaits.commands.CommandEnvelope`)."""

    stand = rng.uniform() < task.zero_command_probability
    c = rng.uniform(-1.0, 1.0, 3) * np.array([E.vx_forward_mps, E.vy_mps, E.yaw_rate_radps])
    if c[0] < 0:
        c[0] *= E.vx_backward_mps / E.vx_forward_mps
    share = E.share(*c)
    if share > task.command_share:
        c *= task.command_share / share
    return (0.0, 0.0, 0.0) if stand else (float(c[0]), float(c[1]), float(c[2]))
