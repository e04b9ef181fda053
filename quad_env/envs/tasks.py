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
    terrain_slope_deg: tuple[float, float] = (0.0, 20.0)
    """The incline of a ``"slope"`` terrain draw [deg]; its uphill heading is uniform in [0°, 360°)."""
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
    # Velocity tracking over the terrain-aware trot, off the flat: a third of the episodes on 6 stairs of 1-15 cm (up
    # or down, from 0.6 m ahead along +x), a third on a plane inclined 0-20° with its uphill in any heading, a third on
    # ±0.5-5 cm rough ground; one push of 6-36 N·s; commands as in velocity. The controller is told the terrain, not
    # the friction (μ 1, told 0.5). Where the analytic trot stands: docs/results.md (terrain_velocity).
    "terrain_velocity": Task(velocity_commands=True, terrain_kinds=("stairs", "slope", "heightfield"),
                             stairs_rise_m=(0.01, 0.15), heightfield_amplitude_m=(0.005, 0.05),
                             terrain_slope_deg=(0.0, 20.0), push_force_N=(30.0, 90.0), push_duration_s=(0.2, 0.4),
                             pushes_per_episode=1),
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


ARENA_HALF_WIDTH_M = 10.0
"""On a velocity task's terrain the stairs' flight and the rough ground's grid span ±this much around the start [m]:
10 s at the envelope's 1 m/s stay on them."""


def slope_normal(incline_deg: float, uphill_heading_deg: float) -> list[float]:
    """The upward unit normal of a plane inclined by ``incline_deg`` [deg] that rises towards the horizontal heading
    ``uphill_heading_deg`` [deg, counter-clockwise from +x]."""
    a, h = math.radians(incline_deg), math.radians(uphill_heading_deg)
    return [-math.sin(a) * math.cos(h), -math.sin(a) * math.sin(h), math.cos(a)]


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
            if task.velocity:  # a command may walk it sideways or turn it: no drop off the flight's sides
                scenario["terrain"]["half_width_m"] = ARENA_HALF_WIDTH_M
        elif kind == "slope":
            scenario["terrain"] = {"kind": "plane", "normal_w": slope_normal(u(task.terrain_slope_deg),
                                                                             float(rng.uniform(0.0, 360.0)))}
        else:
            scenario["terrain"] = {"kind": "heightfield", "amplitude_m": u(task.heightfield_amplitude_m),
                                   "wavelength_m": 1.0, "seed": int(rng.integers(2**31))}
            if task.velocity:  # any command's 10 s stay on it (the default grid lies ahead of the start)
                a = ARENA_HALF_WIDTH_M
                scenario["terrain"].update(region_m=[[-a, a], [-a, a]], resolution_m=0.1)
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
