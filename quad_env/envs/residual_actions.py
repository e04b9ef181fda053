"""The residual env's action tables: how a ∈ [-1, 1]ⁿ adjusts the controller and the gait, one table per gait.

Action zero leaves everything exactly as configured (the analytic controller, bit for bit); whatever the action, the
QP still enforces friction cones, unilateral forces and torque limits.

Static walk (9):  0–2 torso position offset x, y, z ±0.03 m (world axes); 3–4 torso roll, pitch offset ±0.1 rad;
                  5 torso stiffness ×2^a (damping ×√(2^a)); 6 swing-foot stiffness ×2^a; 7 swing apex 0.08 + 0.04 a m
                  (at the next lift-off); 8 the QP's friction coefficient μ0·2^a (μ0: the μ the
                  controller is told, MU0 = 0.5 by default).
Trot (11):        0–2 torso position offset ±0.03 m in the torso reference's frame; 3–4 roll, pitch ±0.1 rad;
                  5, 6 stiffness as the walk's; 7 swing apex 0.1 + 0.04 a m; 8 QP μ0·2^a; 9 the Raibert foothold's
                  feedback gain k = 0.05 + 0.05 a s; 10 the cycle period 0.6 + 0.08 a s (phase kept, see
                  ``TrotGait.set_timing``).
Trot, wide timing (``action_table="trot_wide"``, the same 11 knobs): 10 the period 0.6 + 0.16 a s, and a period
                  shorter than the configured one shortens the trot's load ramps in proportion (25 ms at 0.6 s,
                  20 ms at 0.48 s, 18 ms at 0.44 s), so that they still fit twice into the four-foot phase
                  (β − ½)·T; every other knob as the trot's. Zero action is the analytic trot here too. (The "trot"
                  table's −1 is 0.52 s, the shortest period whose 25 ms ramps fit: the bound its warm start sat at.)
Trot, wide timing and command ramp (``action_table="trot_wide_accel"``, 12): trot_wide's 11 knobs and 11
                  ``command_accel``, the rate limits at which the trot's reference velocity follows a new command,
                  1 m/s² · 4^a and 2 rad/s² · 4^a (0.25–4 m/s²). A quarter of the trot's velocity error on
                  velocity_hard is in the first half second after a command changes, while the reference ramps to it
                  (docs/results.md); this knob lets the policy decide how fast to follow. Zero action: the analytic
                  trot.

Trot, references (``action_table="trot_references"``, 18): the references a constant cannot set, per leg and per
                  step, in legs LF, LH, RF, RH: 0–3 ``foothold_dx_<leg>`` and 4–7 ``foothold_dy_<leg>``, each
                  swing's foothold moved ±0.08 m along the heading frame's x and y (replanned every tick with the
                  Raibert foothold; on terrain before the edge margin and the surface); 8–11 ``swing_apex_<leg>``,
                  the leg's apex 0.1 + 0.04 a m; 12–15 ``swing_time_<leg>``, the leg's next swing lasts T_sw + 0.03 a s
                  (latched at its lift-off; a longer swing is cut at (β − ½)T − u, the most whose load ramp ends
                  before the other pair lifts off: 0.035 s for the trot's 0.6 s, β 0.6, 25 ms); 16 ``torso_dz``
                  ±0.05 m and 17 ``torso_dpitch`` ±0.2 rad, in the torso reference's frame. The controller's gains,
                  the QP's μ (the friction estimate's cap still applies) and the period are the configured ones.
                  Zero action is the analytic trot.

Held knobs (``held_knobs=`` of the residual env, :func:`check_held_knobs`): knobs fixed at an action value every step;
the policy's action is the other knobs, in table order (:func:`free_knobs`), and the env places it among the held
values before :func:`apply_action`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from controllers.gaits.registry import GAITS, gait_entry
from controllers.robots.legs import LEGS

POSITION_OFFSET_M = 0.03
ANGLE_OFFSET_RAD = 0.1
APEX_OFFSET_M = 0.04
MU0 = 0.5
GAIN_OFFSET_S = 0.05
PERIOD_OFFSET_S = 0.08
ACCEL_FACTOR = 4.0
"""``command_accel`` a scales the trot's command rate limits by ACCEL_FACTOR^a."""
_OFFSET_SCALE = np.array([POSITION_OFFSET_M] * 3 + [ANGLE_OFFSET_RAD] * 2)
FOOTHOLD_OFFSET_M = 0.08
SWING_TIME_OFFSET_S = 0.03
REFERENCE_HEIGHT_OFFSET_M = 0.05
REFERENCE_PITCH_OFFSET_RAD = 0.2
"""The references table's scales (its knobs, the module docstring): foothold ±0.08 m a leg and axis, swing
duration ±0.03 s, torso height ±0.05 m and pitch ±0.2 rad; the apex's is the trot's, :data:`APEX_OFFSET_M`."""

ACTION_NAMES = {
    "walk": ("torso_dx", "torso_dy", "torso_dz", "torso_droll", "torso_dpitch", "torso_stiffness", "swing_stiffness",
             "swing_apex", "qp_mu"),
    "trot": ("torso_dx", "torso_dy", "torso_dz", "torso_droll", "torso_dpitch", "torso_stiffness", "swing_stiffness",
             "swing_apex", "qp_mu", "feedback_gain", "period"),
    "trot_references": (*(f"foothold_dx_{leg}" for leg in LEGS), *(f"foothold_dy_{leg}" for leg in LEGS),
                        *(f"swing_apex_{leg}" for leg in LEGS), *(f"swing_time_{leg}" for leg in LEGS),
                        "torso_dz", "torso_dpitch"),
}
"""The knob sets: a table's own knobs (a table may add knobs: :attr:`ActionTable.knobs`). ``walk``: a gait whose
swing apex is its ``apex_m`` (offsets in world axes); ``trot``: a gait with ``set_timing`` (period, apex, foothold
gain, load ramps and command rate limits; offsets in the torso reference's frame); ``trot_references``: a trot's
per-leg references (``set_leg_adjustments``) and its torso's height and pitch."""


@dataclass(frozen=True)
class ActionTable:
    """What an action means.

    Attributes:
        name: the table's name (``action_table=`` of the residual env).
        knob_set: the key of its knobs in :data:`ACTION_NAMES`; a gait takes the tables of its default table's set
            (:attr:`controllers.gaits.registry.GaitEntry.action_table`).
        period_offset_s: the trot's period change per unit of the period knob [s] (T = T0 + period_offset_s · a).
        ramps_follow_period: a period shorter than T0 shortens the load ramps in proportion (u = u0 · T / T0).
        extra_knobs: knobs after the set's own (:data:`ACTION_NAMES`), in order.
        body_frame: the torso offsets are in the torso reference's frame and the gait's timing knobs go through its
            ``set_timing`` (the trot's tables); else offsets in world axes and the apex set on the gait's ``apex_m``.
        family: the knob set of the gaits that take this table (None: its own ``knob_set``); a gait takes every table
            of its default table's family (:func:`gait_tables`).
    """

    name: str
    knob_set: str
    period_offset_s: float = PERIOD_OFFSET_S
    ramps_follow_period: bool = False
    extra_knobs: tuple[str, ...] = ()
    body_frame: bool = False
    family: str | None = None

    @property
    def gait_family(self) -> str:
        """The knob set of the gaits that take this table."""
        return self.knob_set if self.family is None else self.family

    @property
    def knobs(self) -> tuple[str, ...]:
        """The table's knobs, in action order."""
        return ACTION_NAMES[self.knob_set] + self.extra_knobs

    @property
    def label(self) -> str:
        """How messages name the table: its knob set where the knobs are the set's own, else the table's name."""
        return self.name if self.extra_knobs or self.family is not None else self.knob_set


ACTION_TABLES = {"walk": ActionTable("walk", "walk"), "trot": ActionTable("trot", "trot", body_frame=True),
                 "trot_wide": ActionTable("trot_wide", "trot", period_offset_s=0.16, ramps_follow_period=True,
                                          body_frame=True),
                 "trot_wide_accel": ActionTable("trot_wide_accel", "trot", period_offset_s=0.16,
                                                ramps_follow_period=True, extra_knobs=("command_accel",), body_frame=True),
                 "trot_references": ActionTable("trot_references", "trot_references", body_frame=True, family="trot")}


def gait_tables(gait: str) -> tuple[str, ...]:
    """The action tables gait ``gait`` takes: those of its default table's knob set (none: the residual env cannot run
    it)."""
    default = gait_entry(gait).action_table
    if default is None:
        return ()
    return tuple(k for k, t in ACTION_TABLES.items() if t.gait_family == ACTION_TABLES[default].gait_family)


def residual_gaits(velocity_tasks: bool = False) -> list[str]:
    """The registered gaits the residual env can run (those with an action table); ``velocity_tasks``: only those that
    track the velocity tasks' commands."""
    return [name for name, e in GAITS.items()
            if gait_tables(name) and (e.tracks_velocity_commands or not velocity_tasks)]


def table_of(gait: str, name: str | None = None) -> ActionTable:
    """The action table ``name`` of ``gait`` (None: the gait's own table); ``ValueError`` naming the tables of the
    gait for an unknown one or one of another gait."""
    known = gait_tables(gait)
    name = gait_entry(gait).action_table if name is None else name
    if name not in known:
        raise ValueError(f"unknown action_table {name!r} for gait {gait!r}; expected one of {sorted(known)}")
    return ACTION_TABLES[name]


def knob_names(gait: str, table: str | None = None) -> tuple[str, ...]:
    """The knobs of the action table ``table`` of ``gait`` (None: the gait's own), in action order."""
    return table_of(gait, table).knobs


def check_knob_names(given, gait: str, prefix: str = "", table: str | None = None) -> None:
    """``ValueError`` (its message starting with ``prefix``) naming the knobs of ``given`` that the action table
    (``table`` of ``gait``; None: the gait's own) does not have."""
    t = table_of(gait, table)
    names = t.knobs
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise ValueError(f"{prefix}unknown knobs {unknown} of the {t.label} action table; expected some of "
                         f"{list(names)}")


def check_held_knobs(held: dict[str, float] | None, gait: str, table: str | None = None) -> dict[str, float]:
    """Knobs held at a fixed action value, not the policy's (``held_knobs=`` of the residual env), in table order;
    ``ValueError`` naming an unknown knob, a value that is not a finite number in [-1, 1], or a table left with no
    knob for the policy."""
    t = table_of(gait, table)
    names = t.knobs
    if held is None:
        return {}
    if not isinstance(held, dict):
        raise ValueError(f"held_knobs must be a dict {{knob: action value}}, got {held!r}")
    check_knob_names(held, gait, "held_knobs: ", table)
    for name, v in held.items():
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (math.isfinite(v) and -1.0 <= v <= 1.0):
            raise ValueError(f"held_knobs {name}={v!r}: an action value is a finite number in [-1, 1]")
    if len(held) == len(names):
        raise ValueError(f"held_knobs holds every knob of the {t.label} table; leave the policy at least one")
    return {n: float(held[n]) for n in names if n in held}


def free_knobs(gait: str, held: dict[str, float] | None = None, table: str | None = None) -> tuple[str, ...]:
    """The knobs the policy acts on, in table order: the table's, less the held ones."""
    return tuple(n for n in knob_names(gait, table) if n not in (held or {}))


def rpy(roll: float, pitch: float) -> np.ndarray:
    """R_y(pitch) R_x(roll)."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return Ry @ Rx


def _torso_adjust(a: np.ndarray, body_frame: bool, scale: np.ndarray = _OFFSET_SCALE):
    """The reference map of the torso offsets a[:5] (x, y, z, roll, pitch; scaled by ``scale``), or None for zero
    offsets (the reference is left untouched)."""
    if not a[:5].any():  # zero offsets (held torso knobs, the analytic trot): no map
        return None
    offsets = a[:5] * scale
    rot = None if offsets[3] == 0.0 and offsets[4] == 0.0 else rpy(offsets[3], offsets[4])
    shift = None if not np.any(offsets[:3]) else offsets[:3]
    if shift is None and rot is None:
        return None

    def adjust(r):
        pos = r.torso_pos if shift is None else r.torso_pos + (r.torso_rot @ shift if body_frame else shift)
        return r.with_torso(pos, r.torso_rot if rot is None else r.torso_rot @ rot)

    return adjust


def apply_action(table: ActionTable, a: np.ndarray, controller, gait, loop, base_config,
                 mu_cap: float | None = None) -> None:
    """Set the adjustments of the clipped action ``a`` (meaning: ``table``) on the controller, the gait and the
    loop's reference map; ``base_config`` is the gait's configuration at reset (the trot's period, apex, gain and
    load ramps are offsets from it). ``mu_cap`` [-]: the most μ the QP is told, whatever the action
    (:mod:`controllers.wbc.friction_estimate`; None: no cap)."""
    if table.knob_set == "trot_references":
        _apply_references(a, controller, gait, loop, mu_cap)
        return
    mu0 = controller.config.qp.mu  # MU0 unless the episode told the controller another μ
    mu = None if a[8] == 0.0 else mu0 * 2.0 ** a[8]
    if mu_cap is not None and (mu0 if mu is None else mu) > mu_cap:
        mu = mu_cap
    controller.set_adjustments(2.0 ** a[5], 2.0 ** a[6], mu)
    if not table.body_frame:  # the walk's set: the apex at the next lift-off, offsets in world axes
        gait.apex_m = base_config.apex_m + APEX_OFFSET_M * a[7]
        loop.adjust = _torso_adjust(a, body_frame=False)
        return
    period_s = base_config.period_s + table.period_offset_s * a[10]
    unload_s = None  # the configured ramps
    if table.ramps_follow_period:  # T' < T: u' = u T'/T, so that 2u' ≤ (β − ½) T' holds where 2u ≤ (β − ½) T did
        unload_s = base_config.unload_s * min(1.0, period_s / base_config.period_s)
    accel = None  # the configured rate limits
    if "command_accel" in table.extra_knobs:  # trot_wide_accel: a[11] scales both command rate limits
        scale = ACCEL_FACTOR ** a[11]
        accel = (base_config.accel_mps2 * scale, base_config.yaw_accel_radps2 * scale)
    gait.set_timing(period_s, base_config.apex_m + APEX_OFFSET_M * a[7],
                    base_config.feedback_gain_s + GAIN_OFFSET_S * a[9], unload_s, accel)
    loop.adjust = _torso_adjust(a, body_frame=True)


_REFERENCE_TORSO_SCALE = np.array([0.0, 0.0, REFERENCE_HEIGHT_OFFSET_M, 0.0, REFERENCE_PITCH_OFFSET_RAD])


def _apply_references(a: np.ndarray, controller, gait, loop, mu_cap: float | None) -> None:
    """The ``trot_references`` table (module docstring): the gait's per-leg adjustments and the torso's height and
    pitch offsets; the gains and μ as configured (μ cut to ``mu_cap`` where the friction estimate says so)."""
    mu0 = controller.config.qp.mu
    controller.set_adjustments(1.0, 1.0, mu_cap if mu_cap is not None and mu0 > mu_cap else None)
    feet = np.stack([a[0:4], a[4:8]], axis=1) * FOOTHOLD_OFFSET_M
    longest = gait.longest_swing_offset_s()
    swing = np.minimum(a[12:16] * SWING_TIME_OFFSET_S, longest)
    gait.set_leg_adjustments(feet, a[8:12] * APEX_OFFSET_M, swing)
    torso = np.zeros(5)
    torso[2], torso[4] = a[16], a[17]
    loop.adjust = _torso_adjust(torso, body_frame=True, scale=_REFERENCE_TORSO_SCALE)
