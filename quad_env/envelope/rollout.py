"""One rollout of the robustness envelope: a row (controller and gait) in one perturbed world, 10 s, one seed.

A :class:`RolloutSpec` is canonical: two sweeps that need the same world and seed name the same spec (a push of
0 N·s has no direction, a slope of 0° no side), so the cache and the deduplication of a sweep treat them as one.
:func:`run_rollout` is a pure function of its spec (the env's reset noise is seeded), so results are the same in
any process, on any backend, in any order.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

ROWS = {
    "pc_stand": ("pc", "stand"),
    "pc_walk": ("pc", "walk"),
    "pc_trot": ("pc", "trot"),
    "hqp_walk": ("hqp", "walk"),
    "hqp_trot": ("hqp", "trot"),
}
"""Row name → (controller, gait)."""
POLICY_PREFIX = "policy:"
"""A row ``policy:DIR`` is a trained residual policy (a ``quad-train`` run folder over ``AnymalResidual-v0``) acting
on the P.C. in the same worlds (:mod:`quad_env.envelope.policy_row`)."""


def row_kind(row: str) -> tuple[str, str]:
    """(controller, gait) of a row: a key of :data:`ROWS`, or ``("residual", the run's gait)`` for ``policy:DIR``;
    ``ValueError`` naming an unknown row or a folder that is not a residual run."""
    if row in ROWS:
        return ROWS[row]
    if isinstance(row, str) and row.startswith(POLICY_PREFIX):
        from quad_env.envelope.policy_row import policy_gait

        return "residual", policy_gait(row[len(POLICY_PREFIX):])
    raise ValueError(f"unknown row {row!r}: an envelope row is one of {sorted(ROWS)} or {POLICY_PREFIX}DIR (a "
                     "residual policy's run folder)")

DIRECTIONS_DEG = {"forward": 0.0, "forward_left": 45.0, "left": 90.0, "back_left": 135.0, "backward": 180.0,
                  "back_right": 225.0, "right": 270.0, "forward_right": 315.0}
"""The eight horizontal push directions: angle from the robot's initial heading (+x), counter-clockwise [deg]."""

NOMINAL_COMMAND = {"walk": (0.1, 0.0, 0.0), "trot": (0.5, 0.0, 0.0), "stand": (0.0, 0.0, 0.0)}
"""Each gait's command when the command is not the swept quantity (vx [m/s], vy [m/s], yaw rate [rad/s])."""
CYCLE_S = {"walk": 3.2, "trot": 0.6, "stand": 1.0}
"""The gait's cycle [s]: the window a random-phase push starts in."""
DURATION_S = 10.0
PUSH_START_S = 3.0
"""A push at the fixed phase starts here [s] (the gaits start at 0.5 s); at a random phase, up to a cycle later."""
PUSH_DURATION_S = 0.2
PAYLOAD_START_S, PAYLOAD_RAMP_S, COMPENSATION_ON_S = 1.0, 1.0, 3.0
"""The unknown payload is lowered from 1 s over 1 s; compensation (29) samples F̂0 at 3 s."""
SLOPE_FLOOR_MU = 0.8
SLOPE_CONTROLLER_MU_MARGIN = 0.1
"""On slopes the floor's μ is 0.8 and the controller is told 0.7 (the slope experiment's margin)."""
LOST_AFTER_QP_FAILURES = 40
"""A rollout whose QP fails at this many consecutive ticks (0.1 s at 400 Hz) has lost the robot: it stops there and
counts as a fall (``lost_control``). Every such run measured on stairs ended in a fall, and an infeasible QP costs
proxsuite up to 0.26 s a tick to give up on."""
TRACKING_SHARE = 0.5
"""A command holds only if the mean velocity along its axis reaches this share of it (besides no fall)."""


@dataclass(frozen=True)
class RolloutSpec:
    """One rollout. Defaults are the row's nominal world (floor μ 1, controller μ 0.5, no payload, flat, no push).

    Attributes:
        row: a key of :data:`ROWS`.
        seed: the env's reset seed.
        floor_mu, controller_mu: the floor's and the controller's friction coefficients [-].
        payload_kg: unknown payload [kg]; compensated: compensation (29) on at COMPENSATION_ON_S (P.C. only).
        slope_deg: incline [deg]: > 0 the ground rises ahead (walking forward is uphill), < 0 it falls.
        push_Ns: horizontal impulse of a 0.2 s push [N·s]; push_dir: a key of DIRECTIONS_DEG; random_phase: the push
            starts at a seeded random time within one cycle after PUSH_START_S.
        command: (vx, vy, yaw rate) [m/s, m/s, rad/s], None for the gait's nominal.
        duration_s: how long the rollout must stand [s] (10; shorter for smoke tests).
        policy_digest: for a ``policy:DIR`` row, a digest of its model and VecNormalize files (filled in), so that a
            cache never answers for a policy that has since changed.
    """

    row: str
    seed: int = 0
    floor_mu: float = 1.0
    controller_mu: float = 0.5
    payload_kg: float = 0.0
    compensated: bool = False
    slope_deg: float = 0.0
    push_Ns: float = 0.0
    push_dir: str | None = None
    random_phase: bool = False
    command: tuple[float, float, float] | None = None
    duration_s: float = DURATION_S
    policy_digest: str | None = None

    def __post_init__(self) -> None:
        gait = row_kind(self.row)[1]
        if self.row.startswith(POLICY_PREFIX) and self.policy_digest is None:
            from quad_env.envelope.policy_row import policy_digest

            object.__setattr__(self, "policy_digest", policy_digest(self.row[len(POLICY_PREFIX):]))
        if self.push_dir is not None and self.push_dir not in DIRECTIONS_DEG:
            raise ValueError(f"push direction must be one of {list(DIRECTIONS_DEG)}, got {self.push_dir!r}")
        if self.push_Ns == 0.0:  # canonical: no push, no direction or phase
            object.__setattr__(self, "push_dir", None)
            object.__setattr__(self, "random_phase", False)
        if self.command is not None:
            object.__setattr__(self, "command", tuple(float(c) for c in self.command))
            if self.command == NOMINAL_COMMAND[gait]:
                object.__setattr__(self, "command", None)
        for name in ("floor_mu", "controller_mu", "payload_kg", "slope_deg", "push_Ns"):
            object.__setattr__(self, name, round(float(getattr(self, name)), 9) + 0.0)  # + 0.0: no −0.0 in keys

    @property
    def key(self) -> str:
        """The spec as one JSON string (the cache's key; a built-in row's has no ``policy_digest``, as before)."""
        fields = dataclasses.asdict(self)
        if fields["policy_digest"] is None:
            del fields["policy_digest"]
        return json.dumps(fields, sort_keys=True)

    @classmethod
    def from_key(cls, key: str) -> RolloutSpec:
        fields = json.loads(key)
        if fields.get("command") is not None:
            fields["command"] = tuple(fields["command"])
        return cls(**fields)


def _scenario(spec: RolloutSpec):
    from controllers.terrain import plane
    from quad_env.scene import Push, ScenarioConfig

    pushes = ()
    if spec.push_Ns > 0.0:
        a = math.radians(DIRECTIONS_DEG[spec.push_dir])
        force = spec.push_Ns / PUSH_DURATION_S * np.array([math.cos(a), math.sin(a), 0.0])
        start = PUSH_START_S
        if spec.random_phase:  # the same phase for every impulse of a seed: the bisection stays monotone
            start += float(np.random.default_rng([spec.seed, 7]).uniform(0.0, CYCLE_S[row_kind(spec.row)[1]]))
        pushes = (Push(start_s=start, duration_s=PUSH_DURATION_S, force_N=tuple(force)),)
    fields: dict[str, Any] = {"floor_mu": spec.floor_mu, "pushes": pushes}
    if spec.payload_kg > 0.0:
        fields.update(payload_kg=spec.payload_kg, payload_start_s=PAYLOAD_START_S, payload_ramp_s=PAYLOAD_RAMP_S)
    if spec.slope_deg > 0.0:
        fields["slope_deg"] = spec.slope_deg
    elif spec.slope_deg < 0.0:  # falling ahead: the plane tilted the other way about y
        a = math.radians(-spec.slope_deg)
        fields["terrain"] = plane(point=(0.0, 0.0, 0.0), normal=(math.sin(a), 0.0, math.cos(a)))
    return ScenarioConfig(**fields)


def _controller_and_gait(spec: RolloutSpec, scenario):
    from controllers.config import EstimationConfig
    from controllers.trot import trot_controller_config
    from quad_env.experiments.common import (
        Settings,
        default_controller_config,
        make_controller,
        make_trot_controller,
        settings_gait,
        stand_gait,
    )

    kind, gait_name = ROWS[spec.row]
    vx, vy, wz = spec.command or NOMINAL_COMMAND[gait_name]
    settings = Settings(controller=kind, controller_mu=spec.controller_mu, progress=False,
                        gait="walk" if gait_name == "stand" else gait_name, command_vx_mps=vx, command_vy_mps=vy,
                        yaw_rate_radps=wz)
    if spec.compensated and kind == "pc":
        base = default_controller_config()
        if gait_name == "trot":
            base = trot_controller_config(base)
        config = dataclasses.replace(base, estimation=EstimationConfig(compensation_on_s=COMPENSATION_ON_S))
        controller = make_controller(settings, config)
    elif gait_name == "trot":
        controller = make_trot_controller(settings)
    else:
        controller = make_controller(settings)
    gait = stand_gait(scenario) if gait_name == "stand" else settings_gait(settings, scenario, beyond_envelope=True)
    return controller, gait


def run_rollout(spec: RolloutSpec) -> dict[str, Any]:
    """Run ``spec`` for its duration without logging: whether it fell (and when), its mean velocity in the heading
    frame of its start after the gait's first second (vx, vy [m/s], yaw rate [rad/s]) and its QP failures. A
    controller that raises mid-run (a degenerate stance after a fall began) counts as a fall, its ``error`` kept, and
    so does one whose QP fails LOST_AFTER_QP_FAILURES ticks in a row (``lost_control``)."""
    if spec.row.startswith(POLICY_PREFIX):
        from quad_env.envelope.policy_row import run_policy_rollout

        return run_policy_rollout(spec, _scenario(spec))
    from quad_env.experiments.common import make_env
    from quad_env.loop import ControlLoop

    scenario = _scenario(spec)
    controller, gait = _controller_and_gait(spec, scenario)
    env = make_env(scenario)
    env.reset(seed=spec.seed)
    loop = ControlLoop(env, controller, gait)
    loop.reset()
    limit = scenario.motor_torque_limit_Nm
    n = int(round(spec.duration_s * scenario.control_hz))
    t_start = time.perf_counter()
    start = min(int(1.5 * scenario.control_hz), n // 2)  # a second after the gaits start (or half-way)
    p0 = t0 = None
    yaw = yaw_prev = 0.0
    fell_at, diverged, error, lost = None, False, None, False
    consecutive = longest = 0

    def apply(tau):
        return env.step((tau / limit).astype(np.float32))

    for k in range(n):
        try:
            state, _, out, (_, _, terminated, truncated, info) = loop.tick(apply)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:  # the controller gave up: a fall
            fell_at, error = float(env.sim.time), f"{type(exc).__name__}: {exc}"
            break
        heading = heading_of(state.q)
        yaw += math.remainder(heading - yaw_prev, 2.0 * math.pi) if k else heading
        yaw_prev = heading
        if k == start:
            t0, p0, yaw0 = state.t, np.array(state.q[:2]), yaw
        consecutive = consecutive + 1 if out.qp_failed else 0
        longest = max(longest, consecutive)
        if consecutive >= LOST_AFTER_QP_FAILURES:
            fell_at, lost = float(info["time_s"]), True
            break
        if terminated or truncated:
            fell_at = float(info["time_s"]) if terminated else None
            diverged = bool(info.get("diverged", False))
            break
    velocity = mean_velocity(p0, yaw0, t0, state.q, yaw, state.t) if p0 is not None else [0.0, 0.0, 0.0]
    env.close()
    return {"fell": fell_at is not None or diverged, "fall_time_s": fell_at, "diverged": diverged, "error": error,
            "lost_control": lost, "longest_qp_failure_run": longest,
            "velocity": [float(v) for v in velocity], "qp_failures": int(controller.qp_failures),
            "wall_s": time.perf_counter() - t_start}


def heading_of(q: np.ndarray) -> float:
    """The torso's yaw [rad] from the Pinocchio configuration (quaternion x, y, z, w at q[3:7])."""
    x, y, z, w = q[3:7]
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def mean_velocity(p0: np.ndarray, yaw0: float, t0: float, q: np.ndarray, yaw: float, t: float) -> list[float]:
    """Mean (vx, vy) [m/s] in the heading frame at t0 and yaw rate [rad/s] between (p0, yaw0, t0) and (q, yaw, t)."""
    if not t > t0:
        return [0.0, 0.0, 0.0]
    d, dt = np.array(q[:2]) - p0, t - t0
    c, s = math.cos(yaw0), math.sin(yaw0)
    return [(c * d[0] + s * d[1]) / dt, (-s * d[0] + c * d[1]) / dt, (yaw - yaw0) / dt]


def holds(spec: RolloutSpec, result: dict[str, Any]) -> bool:
    """Whether the rollout held: no fall and, when its command is swept, the mean velocity along each commanded
    axis at least TRACKING_SHARE of the command."""
    if result["fell"]:
        return False
    if spec.command is None:
        return True
    for wanted, got in zip(spec.command, result["velocity"], strict=True):
        if wanted != 0.0 and got / wanted < TRACKING_SHARE:
            return False
    return True
