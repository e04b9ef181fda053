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

from controllers.factory import controller_config
from controllers.gaits.registry import GAITS, gait_entry
from controllers.terrain import plane
from controllers.wbc.config import ControllerConfig, EstimationConfig
from controllers.wbc.registry import CONTROLLERS
from quad_env.episode import Episode
from quad_env.eval.driver import reset_with_realism
from quad_env.eval.envelope.policy_row import policy_digest, policy_gait, run_policy_rollout
from quad_env.eval.experiments.common import Settings, make_controller, make_env, make_gait, robot
from quad_env.odometry import LOST_AFTER_QP_FAILURES, ODOMETRY_FROM_S
from quad_env.realism import check_realism
from quad_env.sim.scene import Push, ScenarioConfig

ROWS = {
    "pc_stand": ("pc", "stand"),
    "pc_walk": ("pc", "walk"),
    "pc_trot": ("pc", "trot"),
    "hqp_walk": ("hqp", "walk"),
    "hqp_trot": ("hqp", "trot"),
}
"""The default rows (``--rows``): row name → (controller, gait). Any registered controller and gait make a row
``<controller>_<gait>`` (:func:`row_kind`)."""
RESIDUAL_ROW = "residual"
"""The controller of a ``policy:DIR`` row (:func:`row_kind`): a residual policy acting on the P.C."""
POLICY_PREFIX = "policy:"
"""A row ``policy:DIR`` is a trained residual policy (a ``quad-train`` run folder over ``AnymalResidual-v0``) acting
on the P.C. in the same worlds (:mod:`quad_env.eval.envelope.policy_row`)."""


REALISM_SEP, ZETA_SEP = "@", "/zeta="
"""A built-in row may name a realism and a swing damping ratio: ``pc_trot@anymal/zeta=0.7`` is the P.C.'s trot with the
gait and the controller on the EKF, the ANYdrive drives and the loop delay (:mod:`quad_env.realism`), and the swing
feet's inertia-scaled damping ζ = 0.7 (``SwingGains.damping_ratio``); ``pc_trot`` is ``pc_trot@ideal``."""


def row_options(row: str) -> tuple[str, str, float | None]:
    """(the row without its options, its realism's canonical name, its swing damping ratio or None) of a built-in row;
    ``ValueError`` naming a bad realism or ratio."""
    if row.startswith(POLICY_PREFIX):
        return row, "ideal", None
    base, _, zeta_text = row.partition(ZETA_SEP)
    base, _, real = base.partition(REALISM_SEP)
    zeta = None
    if zeta_text:
        try:
            zeta = float(zeta_text)
        except ValueError:
            zeta = math.nan
        if not (math.isfinite(zeta) and zeta > 0):
            raise ValueError(f"row {row!r}: the swing damping ratio after {ZETA_SEP!r} must be a number > 0")
    return base, check_realism(real or "ideal"), zeta


def row_kind(row: str) -> tuple[str, str]:
    """(controller, gait) of a row: ``<controller>_<gait>`` of a registered controller and gait (:data:`ROWS` lists the
    default ones), with options of :func:`row_options`, or ``("residual", the run's gait)`` for ``policy:DIR``;
    ``ValueError`` naming an unknown row or a folder that is not a residual run."""
    if row in ROWS:
        return ROWS[row]
    if isinstance(row, str) and not row.startswith(POLICY_PREFIX) and (REALISM_SEP in row or ZETA_SEP in row):
        return row_kind(row_options(row)[0])
    controller, _, gait = row.partition("_") if isinstance(row, str) else ("", "", "")
    if controller in CONTROLLERS and gait in GAITS:
        return controller, gait
    if isinstance(row, str) and row.startswith(POLICY_PREFIX):
        return RESIDUAL_ROW, policy_gait(row[len(POLICY_PREFIX):])
    raise ValueError(f"unknown row {row!r}: an envelope row is one of {sorted(ROWS)} or {POLICY_PREFIX}DIR (a "
                     "residual policy's run folder)")

DIRECTIONS_DEG = {"forward": 0.0, "forward_left": 45.0, "left": 90.0, "back_left": 135.0, "backward": 180.0,
                  "back_right": 225.0, "right": 270.0, "forward_right": 315.0}
"""The eight horizontal push directions: angle from the robot's initial heading (+x), counter-clockwise [deg]."""

def push_axis(direction: str) -> np.ndarray:
    """The unit horizontal vector (world) of a key of :data:`DIRECTIONS_DEG`."""
    a = math.radians(DIRECTIONS_DEG[direction])
    return np.array([math.cos(a), math.sin(a), 0.0])


def random_phase_offset_s(seed: int, gait: str) -> float:
    """A push's seeded start within one cycle of ``gait`` after its fixed start [s]: the same for every impulse and
    direction of a reset seed, so a bisection over impulses stays monotone."""
    return float(np.random.default_rng([seed, 7]).uniform(0.0, gait_entry(gait).cycle_s))


DURATION_S = 10.0
PUSH_START_S = 3.0
"""A push at the fixed phase starts here [s] (the gaits start at 0.5 s); at a random phase, up to a cycle later."""
PUSH_DURATION_S = 0.2
PAYLOAD_START_S, PAYLOAD_RAMP_S, COMPENSATION_ON_S = 1.0, 1.0, 3.0
"""The unknown payload is lowered from 1 s over 1 s; compensation (29) samples F̂0 at 3 s."""
SLOPE_FLOOR_MU = 0.8
SLOPE_CONTROLLER_MU_MARGIN = 0.1
"""On slopes the floor's μ is 0.8 and the controller is told 0.7 (the slope experiment's margin)."""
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
        grid: a rollout of the command grid (:mod:`quad_env.eval.envelope.command_grid`): its result adds the mean
            velocity in the heading frame of each instant (``heading_velocity``); left out of the key when False.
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
    grid: bool = False

    def __post_init__(self) -> None:
        gait = row_kind(self.row)[1]
        if self.row.startswith(POLICY_PREFIX) and self.policy_digest is None:
            object.__setattr__(self, "policy_digest", policy_digest(self.row[len(POLICY_PREFIX):]))
        if self.push_dir is not None and self.push_dir not in DIRECTIONS_DEG:
            raise ValueError(f"push direction must be one of {list(DIRECTIONS_DEG)}, got {self.push_dir!r}")
        if self.push_Ns == 0.0:  # canonical: no push, no direction or phase
            object.__setattr__(self, "push_dir", None)
            object.__setattr__(self, "random_phase", False)
        if self.command is not None:
            object.__setattr__(self, "command", tuple(float(c) for c in self.command))
            if self.command == gait_entry(gait).nominal_command:
                object.__setattr__(self, "command", None)
        for name in ("floor_mu", "controller_mu", "payload_kg", "slope_deg", "push_Ns"):
            object.__setattr__(self, name, round(float(getattr(self, name)), 9) + 0.0)  # + 0.0: no −0.0 in keys

    @property
    def key(self) -> str:
        """The spec as one JSON string (the cache's key; a built-in row's has no ``policy_digest``, as before)."""
        fields = dataclasses.asdict(self)
        if fields["policy_digest"] is None:
            del fields["policy_digest"]
        if not fields["grid"]:
            del fields["grid"]
        return json.dumps(fields, sort_keys=True)

    @classmethod
    def from_key(cls, key: str) -> RolloutSpec:
        fields = json.loads(key)
        if fields.get("command") is not None:
            fields["command"] = tuple(fields["command"])
        return cls(**fields)


def _scenario(spec: RolloutSpec):
    pushes = ()
    if spec.push_Ns > 0.0:
        force = spec.push_Ns / PUSH_DURATION_S * push_axis(spec.push_dir)
        start = PUSH_START_S
        if spec.random_phase:
            start += random_phase_offset_s(spec.seed, row_kind(spec.row)[1])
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
    kind, gait_name = row_kind(spec.row)
    _, real, zeta = row_options(spec.row)
    vx, vy, wz = spec.command or gait_entry(gait_name).nominal_command
    settings = Settings(controller=kind, controller_mu=spec.controller_mu, progress=False, command_vx_mps=vx,
                        command_vy_mps=vy, yaw_rate_radps=wz, realism=real, swing_damping_ratio=zeta)
    config = None
    if spec.compensated:  # compensation (29) is the P.C.'s: the HQP rows have none
        base = controller_config(robot(settings.robot), kind, gait_name)
        if isinstance(base, ControllerConfig):
            config = dataclasses.replace(base, estimation=EstimationConfig(compensation_on_s=COMPENSATION_ON_S))
    return make_controller(settings, config, gait=gait_name), make_gait(settings, scenario, gait_name, beyond_envelope=True)


def run_rollout(spec: RolloutSpec) -> dict[str, Any]:
    """Run ``spec`` for its duration without logging: whether it fell (and when), its mean velocity in the heading
    frame of its start after the gait's first second (vx, vy [m/s], yaw rate [rad/s]) and its QP failures. A
    controller that raises mid-run (a degenerate stance after a fall began) counts as a fall, its ``error`` kept, and
    so does one whose QP fails LOST_AFTER_QP_FAILURES ticks in a row (``lost_control``)."""
    if spec.row.startswith(POLICY_PREFIX):
        return run_policy_rollout(spec, _scenario(spec), spec.row[len(POLICY_PREFIX):], COMPENSATION_ON_S)
    scenario = _scenario(spec)
    controller, gait = _controller_and_gait(spec, scenario)
    env = make_env(scenario)
    estimator = reset_with_realism(env, row_options(spec.row)[1], spec.seed)
    n = int(round(spec.duration_s * scenario.control_hz))
    t_start = time.perf_counter()
    episode = Episode.through_env(env, controller, gait, qp_loss_limit=LOST_AFTER_QP_FAILURES,
                                  odometry_start=min(int(ODOMETRY_FROM_S * scenario.control_hz), n // 2),
                                  controller_errors_end=True, estimator=estimator)
    episode.reset()
    end = episode.run(n)
    env.close()
    result = {"fell": end.fell or end.diverged, "fall_time_s": end.fall_time_s, "diverged": end.diverged,
              "error": end.error, "lost_control": end.lost_control, "longest_qp_failure_run": episode.qp_loss.longest,
              "velocity": episode.mean_velocity(), "qp_failures": int(controller.qp_failures),
              "wall_s": time.perf_counter() - t_start}
    if spec.grid:
        result["heading_velocity"] = episode.mean_heading_velocity()
    return result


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
