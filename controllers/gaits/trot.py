"""A trot: diagonal leg pairs swing in turn, footholds from the Raibert heuristic, commands (vx, vy, yaw rate).

The schedule (period T, duty factor β = the share of T a foot is in stance): the pair LF + RH lifts at the cycle's
start, LH + RF half a period later; each swings (1 − β) T. With β > ½ every lift-off and touchdown falls inside a
short four-foot phase of (β − ½) T, in which the leg about to lift is unloaded by ramping its normal-force bound
to zero, and a landed leg is loaded by ramping it up (the paper's normal-force bounds (30)).

* Torso: the heading frame follows the commanded yaw rate; the commanded body velocity (heading frame) is
  rate-limited (``accel_mps2``, ``yaw_accel_radps2``) and integrated into the torso's reference position, which is
  kept within ``max_position_lead_m`` of the measured torso (no wind-up when the body lags); the torso's reference
  velocity is kept within ``max_velocity_lead_mps`` of the measured (a push is not undone at once); height and the
  roll/pitch references are constant.
* Footholds (Raibert with velocity feedback and the centrifugal term), replanned at every tick of the swing:
  p = p_hip + v T_st / 2 + k (v − v_cmd) + (h / 2g) (v × ω_cmd), with p_hip the hip's nominal foot position at
  touchdown (the heading rotated by the yaw command over the rest of the swing), v the measured horizontal base
  velocity, k = ``feedback_gain_s`` and the offset from the hip clipped to ``max_step_m``.
* Swing: from where the foot lifted off to the foothold, a quintic blend in the plane over the first
  ``horizontal_share`` of the swing and a 64 s³(1 − s)³ bump of ``apex_m`` along the normal over all of it: zero
  velocity and acceleration at lift-off and touchdown; the target ends ``touchdown_depth_m`` below the ground. In
  the descending half a foot that is below its reference (it met the ground early: the bump's last 10 % are
  within 5 mm of it) gets its own height as the reference, with no velocity or acceleration along the normal:
  the swing impedance does not pull a landed foot back up (pulled up, it bounced and skidded at 0.2–0.8 m/s
  in the first 40 ms of its stance, measured).

On a plane (the flat floor, a slope) the trot plans on it. On any other terrain (stairs, blocks, height fields,
composites: ``terrain_aware``) it plans on the terrain itself (:mod:`controllers.gaits.trot_terrain`): each foothold is
moved to the nearest point ``TERRAIN_EDGE_MARGIN_M`` + the foot radius from an edge and put on the surface, on the
level (tread, block top) of the swing's first foothold (and frozen from ``TERRAIN_FREEZE_SHARE`` of the swing, so the
foot descends onto one spot), the swing reaches the new level early going up and late going down, its apex is raised
to clear the ground under its path, the early-touchdown rule holds a foot only where it touches the ground, the
torso's height and pitch follow the support (the stance feet and the swing footholds) through a first-order filter of
``TERRAIN_LEVEL_TAU_S`` and come down and pitch where a support would be out of its leg's reach
(:mod:`controllers.gaits.leg_reach`), and each foot gets the terrain's normal at its foothold.

On a plane the reference is one compiled call (:mod:`controllers.gaits.trot_reference`, 0.13 ms a tick against 0.8 ms in
NumPy, measured in the residual trot env); the gait's mutable state is one vector that kernel advances in place.
The terrain path stays in NumPy (its terrain queries are Python), bit for bit as before.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from controllers.dynamics.model import RobotModel
from controllers.gaits.commands import CommandEnvelope
from controllers.gaits.geometry import (
    TERRAIN_EDGE_MARGIN_M,
    foot_contact_points,
    ground_plane_of,
    height_along_normal,
    rot_z,
    terrain_rotation,
)
from controllers.gaits.leg_reach import leg_reach, reach_caps, reach_correction
from controllers.gaits.trajectories import bump, swing_profile
from controllers.gaits.trot_command_grid import TROT_COMMAND_GRID
from controllers.gaits.trot_reference import (
    ADJ_APEX,
    ADJ_DX,
    ADJ_DY,
    ADJ_SIZE,
    ADJ_SWING_S,
    MEM_FEET,
    MEM_HEIGHT_EASE,
    MEM_LIFTOFF,
    MEM_POS,
    MEM_SHIFT0,
    MEM_SIZE,
    MEM_STOPPED_AT,
    MEM_SWING_ADJ,
    MEM_SWINGING,
    MEM_T0,
    MEM_T_LAST,
    MEM_VEL_CMD,
    MEM_YAW,
    P_SIZE,
    PAIR_OFFSET_SHARE,
    feet_needed,
    leg_swing_time,
    stance_force_bound,
    trot_plane_reference,
)
from controllers.gaits.trot_terrain import clearing_apex, foothold_on, level_mode, rot_y, support_level_and_pitch
from controllers.gaits.walk_reference import PACKED_FIELDS
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.terrain import Terrain
from controllers.wbc.config import ControllerConfig

PAIRS = ((True, False, False, True), (False, True, True, False))
"""Which legs (LF, LH, RF, RH) swing in the first and the second half of a cycle: LF + RH, then LH + RF."""

GRAVITY = 9.81

TROT_ENVELOPE = CommandEnvelope(vx_forward_mps=1.0, vx_backward_mps=1.0, vy_mps=0.4, yaw_rate_radps=1.0,
                                measured="ANYmal B, floor μ 1, 10 s, no fall, no QP failure and stance slip under "
                                         "0.1 m/s on reset seeds 0-2, with trot_controller_config's gains",
                                grid=TROT_COMMAND_GRID)
"""The commands this trot was measured to hold. The diamond: its six corners (±1 m/s, ±0.4 m/s sideways, ±1 rad/s in
place) on reset seeds 0–2 and the midpoints of its edges on seed 0 (30 runs; the slow tests trot them): no fall, no
QP failure, stance slip ≤ 0.021 m/s, mean velocity within 0.1 m/s of the command (sideways 0.4 m/s gives 0.30). And
every cell of the 7 × 5 × 5 command grid whose corners all held on seeds 0–4
(:data:`controllers.gaits.trot_command_grid.TROT_COMMAND_GRID`, measured on the trot at :data:`TROT_HEIGHT_SHARE`;
every grid point inside the diamond held too): e.g. (0.8, −0.3, 0.8) and (0.9, 0.35, 0.5), which the diamond alone
refused. The velocity tasks still draw their commands from the diamond
(:func:`quad_env.envs.tasks.sample_velocity_command`)."""


TROT_VERTICAL_STIFFNESS_SCALE = 3.0
TROT_VERTICAL_DAMPING_SCALE = 1.8
"""The trot's torso impedance along world z against the standing gains (ANYmal B: 3000 N/m and 450 N·s/m for 1000 and
250). With the standing gains a 1 m/s trot bounced: the torso rose 1 → 11 cm above its reference within 0.6 s, all
four feet left the floor and it fell at 2.2 s; at 1.5× it still fell, at 2× it held (mean 0.89 m/s), at 3× it holds
at 0.91 m/s (measured, 20 s). Higher damping alone (400 N·s/m on every axis) did not hold."""


TERRAIN_FREEZE_SHARE = 0.6
"""On terrain a swing's foothold is replanned until this share of the swing, then held (the foot descends onto it).
Replanning moves it within one level: the tread or block top of the swing's first foothold (latched at lift-off).
When it could change level, a Raibert foothold drifting across a riser mid-swing moved the goal to the tread behind
it; the foot, by then above the riser, came down on the nosing 14 cm above its new goal and was made a stance foot
there (15 cm stairs up, seed 0, 3.62 s: the goal jumped from x 1.374 to 1.227 at 46 % of the swing; measured)."""
TERRAIN_LEVEL_TAU_S = 0.15
"""On terrain the torso's height and pitch references follow the support's through a first-order filter of this
time constant [s]."""
TERRAIN_TOUCH_M = 0.01
"""On terrain the early-touchdown rule holds a descending foot only within this height of the ground under it [m]."""
TROT_HEIGHT_SHARE = 0.92
"""The trot's torso stands at this share of the robot's standing height (ANYmal B: 0.44 m for 0.48, ANYmal C: 0.48 m
for 0.52) unless ``TrotConfig.height_m`` says otherwise, reached over the start's stand. At the standing height a 1 m/s
trot's stance legs stretched to 0.96 of their straight-knee length (1.06 × the 90 % reach of
:mod:`controllers.gaits.leg_reach`), and every push that fell, every command-grid point that fell and the 15 cm climb
had a stance leg at its straight knee and its joints at 40 N·m when the QP first failed. At 0.92 (0.4416 m) on ANYmal B,
against 0.48, with the velocity lead (the grid, speed and tracking figures at 0.44 m; all measured, reset seeds as
given):

* pushes of 0.15 s from 8 directions, 20 N·s at 1 m/s and 30 N·s at 0.5 m/s: 21 → 0 falls of 80 on seeds 0-4 and
  48 → 1 of 160 on seeds 5-14 (0.44 m without the velocity lead: 2 of 80 and 6 of 160; 0.46 m with it: 6 of 80);
* the command grid's failed corners (0.8, ∓0.3, ±0.8), (1, 0, 0.8), (1, 0.4, 0) and 1.25 m/s hold on seeds 0-4, and
  1.5 m/s on 3 of 5; tracking moves by at most 0.006 m/s (1.0 → 0.919, 0.5 → 0.498, 0.4 sideways → 0.296);
* 20° slopes at 0.5 m/s rising ahead, behind, left and right: no fall on seeds 0-4 (the rise to the left fell on
  seed 1 before);
* 15 cm stairs at 0.3 m/s: up on 5 of 5 (2 of 5 before), down on 4 of 5 (none before) once the descent crouch went
  (below); then on seeds 5-14, never used: up 10 of 10, down 8 of 10.

The descent crouch it replaces (0.2 m per radian of nose-down pitch on terrain, tuned at the standing height) made the
lower trot fall on every 12 cm descent (5 of 5); without it 10, 12 and 15 cm descents hold on seeds 0-4."""


TROT_VELOCITY_LEAD_MPS = 0.3
"""How far the torso's reference velocity may differ from the measured base velocity [m/s]: after a push the torso's
impedance asks for at most D × 0.3 m/s (75 N on ANYmal B) to bring the body back to the commanded velocity, and the
reference velocity returns to the command as the body does. Without the limit a push against the motion (backward,
back-left, back-right during a 1 m/s trot, 20 N·s over 0.15 s) asked for 175 N at once through the two stance feet of
a trot; with the friction the QP is told (0.5) and a two-foot support that cannot hold the moment of that force about
the torso's height, the stance legs reached their 40 N·m limits and their straight knees, and it fell in 12 of 15
runs (reset seeds 0-4). With it none of those fell; over all eight directions at 1 m/s (20 N·s) and 0.5 m/s (30 N·s)
the falls went from 40 to 21 of 80 on seeds 0-4 (where 0.15, 0.3 and 0.5 m/s were tried: 35, 21, 33 falls) and from
74 to 48 of 160 on seeds 5-14, which the choice never saw. Pushes along or across the motion are not helped: there a
stance leg reaches its straight knee (measured at the standing height, before :data:`TROT_HEIGHT_SHARE`)."""

TROT_QP_MAX_ITER = 1000
"""The trot's QP iteration bound: a few two-stance QPs need more than the default 200 (4 fallbacks in the 40 s
stand → walk → stand → trot → stand run at 200, 1 at 400, none at 1000; measured)."""


TROT_QP_MAX_ITER_AFTER_FAILURE = 50
"""The trot's bound while the previous tick's QP failed. A falling trot's QPs are infeasible (violations 3.6-403 at
the bound) and each cost 75-270 ms at 1000 iterations, 9-47 ms at 200; in exploring training episodes on
velocity_extreme 28 of 781 policy steps, all with fallbacks, took 89 % of the time at 1000 (measured). The QPs
solved right after a failure needed at most 27 (inner) iterations (26 of them in 60 s of exploring episodes each of
velocity_hard and velocity_extreme), so 50 keeps every one of them solved: the same exploring episodes are
bit-identical at 200 and at 50, and 1.20x (velocity_hard) and 1.78x (velocity_extreme) faster at 50. The default
bound of the first failure is kept."""


def trot_controller_config(config: ControllerConfig) -> ControllerConfig:
    """``config`` with the torso's vertical stiffness and damping scaled for trotting (the scales above), the QP's
    iteration bound raised to :data:`TROT_QP_MAX_ITER` and, after a failed QP, :data:`TROT_QP_MAX_ITER_AFTER_FAILURE`."""
    t = config.torso
    K = (*t.K_lin_N_per_m[:2], t.K_lin_N_per_m[2] * TROT_VERTICAL_STIFFNESS_SCALE)
    D = (*t.D_lin_Ns_per_m[:2], t.D_lin_Ns_per_m[2] * TROT_VERTICAL_DAMPING_SCALE)
    return dataclasses.replace(config, torso=dataclasses.replace(t, K_lin_N_per_m=K, D_lin_Ns_per_m=D),
                               qp=dataclasses.replace(config.qp, max_iter=max(config.qp.max_iter, TROT_QP_MAX_ITER),
                                                      max_iter_after_failure=TROT_QP_MAX_ITER_AFTER_FAILURE))


@dataclass(frozen=True)
class TrotConfig:
    """A trot. Speeds in the heading frame.

    Attributes:
        vx_mps, vy_mps, yaw_rate_radps: the command [m/s, rad/s] (``TrotGait.set_command`` changes it).
        period_s: one cycle, both pairs swinging once [s] (ANYmal-class trots: 0.6–0.7 s).
        duty: share of the period a foot is in stance, in (0.5, 0.8) (ANYmal-class: 0.5–0.6).
        height_m: base height above flat ground [m], None for :data:`TROT_HEIGHT_SHARE` of the robot's standing
            height; the torso eases to it from where it stood over the start's stand.
        start_s: standing time before the first lift-off [s].
        apex_m: swing apex along the normal [m].
        horizontal_share: share of the swing in which the foot's motion along the ground reaches the foothold; it
            then only descends (a foot that lands early lands without sliding).
        feedback_gain_s: k of the Raibert foothold's velocity feedback [s].
        max_step_m: the foothold's largest offset from the hip's nominal position, per axis [m].
        accel_mps2, yaw_accel_radps2: rate limits of the commanded velocity and yaw rate.
        max_position_lead_m: how far the torso's reference position may run ahead of the measured torso [m].
        max_velocity_lead_mps: how far the torso's reference velocity may differ from the measured base velocity in
            the plane [m/s] (``math.inf``: no limit); see :data:`TROT_VELOCITY_LEAD_MPS`.
        unload_s: the normal-force ramp before lift-off and after touchdown [s] (inside the four-foot phase).
        touchdown_depth_m: the swing target ends this far below the ground [m].
        f_min_N, f_max_N: the normal-force bounds of a loaded stance foot [N]. A leading foot is unloaded by the
            torso's acceleration towards it; 20 N keeps it from skidding (at 10 N: 0.28–0.84 m/s stance slip on
            the trot experiment's runs, measured).
        beyond_envelope: accept commands outside :data:`TROT_ENVELOPE` (for the experiments that measure it).
        stand_along_gravity: on a sloped plane the torso stands above its footholds' centre along gravity
            (:func:`gravity_shift`, eased in over the start's stand) instead of along the plane's normal; no change on
            flat ground or on terrain the trot plans on (stairs, blocks, height fields).
    """

    vx_mps: float = 0.0
    vy_mps: float = 0.0
    yaw_rate_radps: float = 0.0
    period_s: float = 0.6
    duty: float = 0.6
    height_m: float | None = None
    start_s: float = 0.5
    apex_m: float = 0.1
    horizontal_share: float = 0.85
    feedback_gain_s: float = 0.05
    max_step_m: float = 0.3
    accel_mps2: float = 1.0
    yaw_accel_radps2: float = 2.0
    max_position_lead_m: float = 0.05
    max_velocity_lead_mps: float = TROT_VELOCITY_LEAD_MPS
    unload_s: float = 0.025
    touchdown_depth_m: float = 0.002
    f_min_N: float = 20.0
    f_max_N: float = 1000.0
    beyond_envelope: bool = False
    stand_along_gravity: bool = True

    def __post_init__(self) -> None:
        if self.beyond_envelope:  # measuring past the envelope (quad-eval --experiment trot): finite is enough
            for name in ("vx_mps", "vy_mps", "yaw_rate_radps"):
                if not math.isfinite(getattr(self, name)):
                    raise ValueError(f"{name} must be finite, got {getattr(self, name)}")
        else:
            TROT_ENVELOPE.check("trot", self.vx_mps, self.vy_mps, self.yaw_rate_radps)
        if not (math.isfinite(self.period_s) and 0.2 <= self.period_s <= 2.0):
            raise ValueError(f"period_s must be in [0.2, 2] s, got {self.period_s}")
        if not (math.isfinite(self.duty) and 0.5 < self.duty < 0.8):
            raise ValueError(f"duty must be in (0.5, 0.8): above 0.5 so that a four-foot phase of (duty − 0.5)·period "
                             f"separates the pairs' swings, got {self.duty}")
        if not (self.max_velocity_lead_mps > 0):  # NaN fails too; math.inf is allowed (no limit)
            raise ValueError(f"max_velocity_lead_mps must be > 0 m/s (math.inf: no limit), got "
                             f"{self.max_velocity_lead_mps}")
        if not (math.isfinite(self.horizontal_share) and 0.5 <= self.horizontal_share <= 1.0):
            raise ValueError(f"horizontal_share must be in [0.5, 1], got {self.horizontal_share}")
        if not 0 < 2 * self.unload_s <= (self.duty - 0.5) * self.period_s + 1e-12:
            raise ValueError(f"unload_s {self.unload_s} s must fit twice into the four-foot phase of "
                             f"{(self.duty - 0.5) * self.period_s:.3f} s (duty − 0.5)·period")

    @property
    def swing_s(self) -> float:
        return (1.0 - self.duty) * self.period_s

    @property
    def stance_s(self) -> float:
        return self.duty * self.period_s


class _MemField:
    """A named field of a :class:`TrotGait`'s state vector ``_mem``: reading gives a view of shape ``shape`` (a float
    for a scalar field), assigning writes into the vector (so the compiled kernel and the NumPy terrain path share it)."""

    def __init__(self, start: int, shape: tuple[int, ...] = ()) -> None:
        self.start, self.shape = start, shape
        self.stop = start + int(np.prod(shape))

    def __get__(self, gait, owner=None):
        if gait is None:
            return self
        if not self.shape:
            return float(gait._mem[self.start])
        return gait._mem[self.start:self.stop].reshape(self.shape)

    def __set__(self, gait, value) -> None:
        if self.shape:
            self.__get__(gait)[...] = value
        else:
            gait._mem[self.start] = value


class TrotGait:
    """The trot of the module docstring; a :class:`controllers.contracts.Gait`."""

    def __init__(self, robot: RobotModel, config: TrotConfig | None = None, terrain: Terrain | None = None) -> None:
        self.robot = robot
        self.config = config or TrotConfig()
        self.terrain = terrain
        self.terrain_aware = terrain is not None and not terrain.constant_tangent_plane
        """Whether the trot plans on the terrain itself (see the module docstring) or on its tangent plane."""
        if self.terrain_aware:
            self._shoulders, self._reach = leg_reach(robot)
        self.normal, ground_point = ground_plane_of(terrain, (0.0, 0.0, 1.0), None)
        self.ground_point = np.zeros(3) if ground_point is None else ground_point
        self.Rt = terrain_rotation(self.normal)
        self._normals = np.tile(self.normal, (4, 1))
        h = trot_height(robot, self.config)
        self._height = height_along_normal(h, self.normal)
        self.command = np.array([self.config.vx_mps, self.config.vy_mps, self.config.yaw_rate_radps])
        self._mem = np.zeros(MEM_SIZE)
        """The gait's mutable state, one vector (layout ``controllers.gaits.trot_reference.MEM_*``): on a plane the compiled
        kernel advances it in place; the properties below name its fields for the terrain path and the methods."""
        self._mem[MEM_STOPPED_AT] = np.nan
        self._params_of: TrotConfig | None = None  # the config self._params was packed from
        self._params = np.zeros(P_SIZE)
        self._shift = gravity_shift(self.normal, self._height) if self.config.stand_along_gravity else np.zeros(3)
        """The torso's offset from its support centre's normal line (world) [m]: :func:`gravity_shift`."""
        # The fields the plane's reference never changes (normals; torso_angacc zero); the kernel packs the others.
        self._packed_base = Reference.trusted((True,) * 4, torso_pos=np.zeros(3), torso_rot=np.eye(3),
                                              normals=self._normals)
        self._no_feet = np.zeros((4, 3))
        self._leg_adj = np.zeros((4, ADJ_SIZE))
        """The per-leg adjustments (:meth:`set_leg_adjustments`; layout ``controllers.gaits.trot_reference.ADJ_*``)."""
        self._ready = False
        self._stop_requested = False
        self._stopped_at = None

    # --- the state vector's fields (see _MemField) ---------------------------------------------
    _vel_cmd = _MemField(MEM_VEL_CMD, (3,))
    _yaw = _MemField(MEM_YAW)
    _pos = _MemField(MEM_POS, (3,))
    _t_last = _MemField(MEM_T_LAST)
    _t0 = _MemField(MEM_T0)
    _feet = _MemField(MEM_FEET, (4, 3))
    _liftoff = _MemField(MEM_LIFTOFF, (4, 3))
    _swinging = _MemField(MEM_SWINGING, (4,))
    """Whether each leg is in its swing (1.0 / 0.0)."""
    _swing_adj = _MemField(MEM_SWING_ADJ, (4,))
    """Each leg's swing-duration offset, latched at its latest lift-off [s]."""

    @property
    def _stopped_at(self) -> float | None:
        t = self._mem[MEM_STOPPED_AT]
        return None if np.isnan(t) else float(t)

    @_stopped_at.setter
    def _stopped_at(self, value: float | None) -> None:
        self._mem[MEM_STOPPED_AT] = np.nan if value is None else value

    # --- commands ------------------------------------------------------------------------------
    def set_command(self, vx_mps: float, vy_mps: float, yaw_rate_radps: float) -> None:
        """A new command (heading frame), reached at the configured rate limits."""
        TrotConfig(vx_mps=vx_mps, vy_mps=vy_mps, yaw_rate_radps=yaw_rate_radps,
                   beyond_envelope=self.config.beyond_envelope)  # validation
        self.command = np.array([vx_mps, vy_mps, yaw_rate_radps], dtype=float)

    def set_timing(self, period_s: float, apex_m: float, feedback_gain_s: float, unload_s: float | None = None,
                   accel: tuple[float, float] | None = None) -> None:
        """Change the cycle period [s], the swing apex [m], the foothold feedback gain k [s], unless None the load
        ramps ``unload_s`` [s] and the command's rate limits ``accel`` = (accel_mps2 [m/s²], yaw_accel_radps2
        [rad/s²]) (a residual policy's adjustments); values equal to the current ones change nothing.
        A new period keeps the cycle's phase: the clock's origin moves so that every leg's swing progress
        s = t_swing / T_swing is continuous (a swing in flight finishes at the new speed). ``ValueError`` (from
        :class:`TrotConfig`) for a period, apex, gain or ramp it refuses (ramps that do not fit the four-foot phase)."""
        c = self.config
        unload_s = c.unload_s if unload_s is None else float(unload_s)
        accel_mps2, yaw_accel_radps2 = (c.accel_mps2, c.yaw_accel_radps2) if accel is None else map(float, accel)
        if (period_s == c.period_s and apex_m == c.apex_m and feedback_gain_s == c.feedback_gain_s
                and unload_s == c.unload_s and accel_mps2 == c.accel_mps2 and yaw_accel_radps2 == c.yaw_accel_radps2):
            return
        if not (math.isfinite(feedback_gain_s) and feedback_gain_s >= 0):
            raise ValueError(f"feedback_gain_s must be a finite number >= 0 s, got {feedback_gain_s}")
        if not (math.isfinite(apex_m) and apex_m > 0):
            raise ValueError(f"apex_m must be a finite number > 0 m, got {apex_m}")
        for name, value in (("accel_mps2", accel_mps2), ("yaw_accel_radps2", yaw_accel_radps2)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value}")
        new = dataclasses.replace(c, period_s=float(period_s), apex_m=float(apex_m),
                                  feedback_gain_s=float(feedback_gain_s), unload_s=unload_s, accel_mps2=accel_mps2,
                                  yaw_accel_radps2=yaw_accel_radps2)
        if self._ready and period_s != c.period_s:
            tc = self._t_last - self._t0 - c.start_s  # time into the trot at the latest reference
            if tc > 0:  # re-anchor the clock: tc' / T' = tc / T
                self._t0 = self._t_last - c.start_s - tc * new.period_s / c.period_s
        self.config = new

    def set_leg_adjustments(self, foothold_offsets_m, apex_offsets_m, swing_offsets_s) -> None:
        """Per-leg adjustments of the steps (a residual policy's references; legs LF, LH, RF, RH), held until changed:

        * ``foothold_offsets_m`` (4 × 2): added to each swing's planned foothold along the heading frame's x and y
          [m], replanned every tick as the foothold itself is (on terrain: before the edge margin and the surface, and
          until the foothold freezes);
        * ``apex_offsets_m`` (4): added to the swing apex [m], at once on a plane (as :meth:`set_timing`'s apex); on
          terrain the apex a swing keeps only rises (it must clear the ground);
        * ``swing_offsets_s`` (4): added to the swing's duration [s], latched at the leg's next lift-off (a swing in
          flight keeps its duration): its touchdown comes earlier (< 0) or later (> 0), its lift-off stays where the
          schedule has it.

        All zeros: the analytic trot, bit for bit. ``ValueError`` for a wrong shape, a non-finite value, an apex that
        would not be > 0, a swing that would not last > 0 s, or one lengthened by more than
        :meth:`longest_swing_offset_s` (its load ramp must end before the other pair lifts off)."""
        d = np.asarray(foothold_offsets_m, dtype=float)
        apex = np.asarray(apex_offsets_m, dtype=float)
        swing = np.asarray(swing_offsets_s, dtype=float)
        for name, value, shape in (("foothold_offsets_m", d, (4, 2)), ("apex_offsets_m", apex, (4,)),
                                   ("swing_offsets_s", swing, (4,))):
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be finite with shape {shape}, got {value!r}")
        c = self.config
        if np.any(c.apex_m + apex <= 0):
            raise ValueError(f"apex_offsets_m {apex} leave an apex <= 0 m with apex_m {c.apex_m}")
        longest = self.longest_swing_offset_s()
        if np.any(c.swing_s + swing <= 0) or np.any(swing > longest + 1e-12):
            raise ValueError(f"swing_offsets_s {swing} must keep each swing in (0, {c.swing_s + longest:.4f}] s: "
                             f"a swing of {c.swing_s:.4f} s may grow by at most (duty − 0.5)·period − unload_s = "
                             f"{longest:.4f} s")
        adj = self._leg_adj
        adj[:, ADJ_DX], adj[:, ADJ_DY], adj[:, ADJ_APEX], adj[:, ADJ_SWING_S] = d[:, 0], d[:, 1], apex, swing

    def longest_swing_offset_s(self) -> float:
        """The most a swing may be lengthened [s]: its touchdown's load ramp must end before the other pair's lift-off,
        (duty − ½)·period − unload_s."""
        c = self.config
        return max(0.0, (c.duty - 0.5) * c.period_s - c.unload_s)

    def stop(self) -> None:
        """Stop back to a stand: the command goes to zero (at the rate limits), and at the first four-foot phase
        after the commanded velocity has reached zero every foot stays down (:attr:`stopped` turns True; the
        torso then holds its reference). A stopped trot does not start again: reset it, or use a new gait."""
        self.command = np.zeros(3)
        self._stop_requested = True

    @property
    def stopping(self) -> bool:
        """Whether :meth:`stop` has been called."""
        return self._stop_requested

    @property
    def stopped(self) -> bool:
        """Whether the trot has stopped back to a stand (see :meth:`stop`)."""
        return self._stopped_at is not None

    # --- planning ------------------------------------------------------------------------------
    def reset(self, state: RobotState) -> None:
        """Stand where the robot is; the nominal foot offsets in the heading frame come from the nominal posture."""
        q = np.array(self.robot.nominal_q)
        feet_nominal = foot_contact_points(self.robot, q, np.array([0.0, 0.0, 1.0]))
        self._hip_offsets = feet_nominal[:, :2] - q[:2]  # foot under each hip, heading frame [m]
        R0 = pin.Quaternion(np.array(state.q[3:7])).toRotationMatrix()
        self._yaw = math.atan2(R0[1, 0], R0[0, 0])
        feet = foot_contact_points(self.robot, state.q, self.normal)
        centre = feet.mean(axis=0)
        centre = centre - self.normal * (self.normal @ (centre - self.ground_point))
        self._pos = centre + self._height * self.normal  # torso reference position (world)
        shift = self._shift
        self._mem[MEM_SHIFT0] = 0.0
        if shift.any():  # how far towards its place along gravity the torso stands now (a slope's reset may stand it
            # there already): the share of the offset, from which the reference eases to the whole of it
            self._mem[MEM_SHIFT0] = min(1.0, max(0.0, float((np.asarray(state.q[:3]) - self._pos) @ shift
                                                             / (shift @ shift))))
        self._mem[MEM_HEIGHT_EASE] = float(self.normal @ (np.asarray(state.q[:3]) - self._pos))
        self._vel_cmd = np.zeros(3)  # rate-limited (vx, vy, yaw rate), heading frame
        self._t_last = state.t
        self._t0 = state.t
        self._feet = feet.copy()  # where each foot stands (world)
        self._liftoff = feet.copy()
        self._swinging = np.zeros(4, dtype=bool)
        self._swing_adj = np.zeros(4)
        if self.terrain_aware:
            self._goal = feet.copy()  # each swing's foothold (world), held once frozen
            self._apex = np.full(4, self.config.apex_m)
            self._apex_inputs = np.full((4, 4), np.nan)  # per swing: the foothold and the apex the raise was for
            self._tread = np.full(4, np.nan)  # per swing: the level its footholds stay on (its first foothold's)
            self._level = support_level_and_pitch(feet, self._yaw)[0]  # the torso starts level
            self._mem[MEM_HEIGHT_EASE] = float(state.q[2] - (self._level + self._height))
            self._pitch = 0.0
            self._reach_drop = 0.0  # how far the torso stands lower, and pitches nose down, to keep the feet in reach
            self._reach_tilt = 0.0
        self._stop_requested = False
        self._stopped_at = None
        self._ready = True

    def phase(self, t: float) -> float:
        """Cycle phase in [0, 1) (0 at the first pair's lift-off); 0 while standing."""
        tc = t - self._t0 - self.config.start_s
        return 0.0 if tc < 0 else (tc / self.config.period_s) % 1.0

    def _leg_swing_duration(self, leg: int) -> float:
        """Leg ``leg``'s swing duration [s]: the configured one plus the offset latched at its latest lift-off."""
        return self.config.swing_s + self._swing_adj[leg]

    def _leg_swing_s(self, t: float, leg: int) -> float | None:
        """How long leg ``leg`` has been swinging at ``t`` [s], or None when it is in stance."""
        c = self.config
        ts = leg_swing_time(t - self._t0 - c.start_s, PAIR_OFFSET_SHARE[leg] * c.period_s, c.period_s,
                            self._leg_swing_duration(leg))
        return None if ts < 0 else ts

    def _force_bound(self, t: float, leg: int) -> float:
        """The normal-force bound of a stance leg: ramped to 0 before its lift-off, up after its touchdown [N]."""
        c = self.config
        return stance_force_bound(t - self._t0 - c.start_s, PAIR_OFFSET_SHARE[leg] * c.period_s, c.period_s,
                                  self._leg_swing_duration(leg), c.unload_s, c.f_max_N)

    # --- the reference ---------------------------------------------------------------------------
    def reference(self, t: float, state: RobotState | None = None) -> Reference:
        """The reference at ``t`` [s]; ``state`` (needed once trotting) gives the measured body velocity for the
        footholds and the torso position the reference may not run ahead of."""
        if not self._ready:
            raise RuntimeError("call reset(state) before reference(t)")
        if not self.terrain_aware:
            return self._plane_reference(t, state)
        return self._terrain_reference(t, state)

    def _plane_reference(self, t: float, state: RobotState | None) -> Reference:
        """:meth:`reference` on a plane: one call of the compiled :func:`controllers.gaits.trot_reference.trot_plane_reference`
        (the measured feet read by Pinocchio only at a lift-off or in a swing's descending half)."""
        if self._params_of is not self.config:
            self._params = plane_params(self.config, self._height, self._shift)
            self._params_of = self.config
        P, mem = self._params, self._mem
        if state is None:
            buffer, code = trot_plane_reference(mem, P, self.Rt, self.normal, self.ground_point, self._hip_offsets,
                                                self.command, self._stop_requested, t, False, self._no_feet[0],
                                                self._no_feet[0], self._no_feet[0], self._no_feet, self._leg_adj)
        else:
            q = state.q  # RobotState's arrays are float64 ndarrays
            feet = (foot_contact_points(self.robot, q, self.normal) if feet_needed(mem, P, t) else self._no_feet)
            buffer, code = trot_plane_reference(mem, P, self.Rt, self.normal, self.ground_point, self._hip_offsets,
                                                self.command, self._stop_requested, t, True, q[:3], q[3:7],
                                                state.v[:3], feet, self._leg_adj)
        return self._packed_base.with_packed(_STANCE_OF_CODE[code], buffer, PACKED_FIELDS)

    def _terrain_reference(self, t: float, state: RobotState | None) -> Reference:
        """:meth:`reference` on terrain (stairs, blocks, height fields): planned in Python, with terrain queries.
        The state vector's fields are read through views bound once a tick (the named fields build one per read)."""
        c = self.config
        mem = self._mem
        vel_cmd = mem[MEM_VEL_CMD:MEM_VEL_CMD + 3]
        pos = mem[MEM_POS:MEM_POS + 3]
        feet = mem[MEM_FEET:MEM_FEET + 12].reshape(4, 3)
        liftoff = mem[MEM_LIFTOFF:MEM_LIFTOFF + 12].reshape(4, 3)
        swinging = mem[MEM_SWINGING:MEM_SWINGING + 4]
        swing_adj = mem[MEM_SWING_ADJ:MEM_SWING_ADJ + 4]
        normal, goals, apexes, leg_adj = self.normal, self._goal, self._apex, self._leg_adj
        dt = max(0.0, t - mem[MEM_T_LAST])
        mem[MEM_T_LAST] = t
        t0 = mem[MEM_T0]
        trotting = t - t0 >= c.start_s
        target = self.command if trotting else np.zeros(3)
        if dt > 0:
            lim = np.array([c.accel_mps2, c.accel_mps2, c.yaw_accel_radps2]) * dt
            acc_cmd = np.minimum(np.maximum(target - vel_cmd, -lim), lim) / dt  # np.clip's arithmetic
        else:
            acc_cmd = np.zeros(3)
        vel_cmd[:] = vel_cmd + acc_cmd * dt
        yaw = mem[MEM_YAW] + vel_cmd[2] * dt
        mem[MEM_YAW] = yaw
        Rh = self.Rt @ rot_z(yaw)  # heading frame in world (z along the normal)
        v_plane = Rh @ np.array([vel_cmd[0], vel_cmd[1], 0.0])  # the commanded velocity in the plane (world)
        w_yaw = Rh[:, 2] * vel_cmd[2]
        a_w = Rh @ np.array([acc_cmd[0], acc_cmd[1], 0.0]) + cross3(w_yaw, v_plane)
        v_base = None if state is None else _world_base_velocity(state)
        v_ref = v_plane if v_base is None else velocity_within_lead(v_plane, v_base, normal, c.max_velocity_lead_mps)
        pos[:] = pos + v_ref * dt
        if state is not None:  # the reference never runs more than max_position_lead_m ahead of the torso
            lead = pos - state.q[:3]
            lead -= normal * (normal @ lead)
            n = math.sqrt(lead.dot(lead))  # np.linalg.norm's arithmetic
            if n > c.max_position_lead_m:
                pos[:] = pos - lead * (1.0 - c.max_position_lead_m / n)
        # height and pitch follow the support (stance feet, swing footholds)
        level, pitch = support_level_and_pitch(np.where(swinging[:, None], goals, feet), yaw)
        gain = min(1.0, dt / TERRAIN_LEVEL_TAU_S)
        level_rate = (level - self._level) / TERRAIN_LEVEL_TAU_S
        pitch_rate = (pitch - self._pitch) / TERRAIN_LEVEL_TAU_S
        self._level += gain * (level - self._level)
        self._pitch += gain * (pitch - self._pitch)
        ease, ease_rate, ease_acc = start_height_ease(mem[MEM_HEIGHT_EASE], t - t0, c.start_s)
        pos[2] = self._level + self._height + ease
        v_w = v_ref + np.array([0.0, 0.0, level_rate + ease_rate])
        a_w = a_w + np.array([0.0, 0.0, ease_acc])
        stance = [True, True, True, True]
        foot_pos = np.zeros((4, 3))
        foot_vel = np.zeros((4, 3))
        foot_acc = np.zeros((4, 3))
        f_max = np.empty(4)
        to_touchdown = np.zeros(4)  # per swing leg, the time to its touchdown [s]
        v_meas = v_w if v_base is None else v_base
        raibert = None  # the footholds' offset from the hips, the same for every leg this tick (_raibert_offset)
        feet_now = None  # the feet's contact points, computed when a descending swing foot needs them
        tc = t - t0 - c.start_s  # time into the trot [s]
        period, swing_s = c.period_s, c.swing_s
        if (self._stop_requested and self._stopped_at is None and not np.any(vel_cmd)
                and not swinging.any() and all(self._leg_swing_s(t, leg) is None for leg in range(4))):
            self._stopped_at = t
        stopped = self._stopped_at is not None
        for leg in range(4):
            if stopped:
                f_max[leg] = c.f_max_N
                continue
            offset = PAIR_OFFSET_SHARE[leg] * period
            ts = leg_swing_time(tc, offset, period, swing_s + swing_adj[leg])  # _leg_swing_s: < 0 in stance
            if ts < 0:
                if swinging[leg]:  # touched down: it stands where it landed
                    swinging[leg] = False
                    feet[leg] = goals[leg]
                f_max[leg] = stance_force_bound(tc, offset, period, swing_s + swing_adj[leg], c.unload_s, c.f_max_N)
                continue
            if not swinging[leg]:  # lift-off: the swing starts where the foot is
                swinging[leg] = True
                if state is not None:
                    liftoff[leg] = foot_contact_points(self.robot, state.q, normal)[leg]
                else:
                    liftoff[leg] = feet[leg]
                apexes[leg] = self._leg_apex(leg)
                self._apex_inputs[leg] = np.nan
                self._tread[leg] = np.nan
                swing_adj[leg] = leg_adj[leg, ADJ_SWING_S]  # the step's duration, latched
            stance[leg] = False
            f_max[leg] = 0.0
            T = swing_s + swing_adj[leg]
            to_touchdown[leg] = T - ts
            s = ts / T
            p0 = liftoff[leg]
            if s < TERRAIN_FREEZE_SHARE:
                if raibert is None:
                    raibert = self._raibert_offset(v_meas, v_plane, w_yaw)
                xy = self._foothold(leg, Rh, v_plane, raibert, T - ts)[:2]
                tread = self._tread[leg]
                goals[leg] = foothold_on(self.terrain, xy, TERRAIN_EDGE_MARGIN_M + self.robot.foot_radius,
                                         None if math.isnan(tread) else tread)
                if math.isnan(tread):
                    self._tread[leg] = goals[leg][2]
            goal = goals[leg]
            rise = goal[2] - p0[2]
            mode = level_mode(rise)
            apex_in = self._leg_apex(leg)
            inputs = self._apex_inputs[leg]
            if not (inputs[3] == apex_in and inputs[0] == goal[0] and inputs[1] == goal[1] and inputs[2] == goal[2]):
                # the same swing, foothold and apex give the same raise: none to add (the foothold is held from
                # TERRAIN_FREEZE_SHARE of the swing)
                apexes[leg] = max(apexes[leg], clearing_apex(self.terrain, p0, goal, c.horizontal_share, mode,
                                                             apex_in, self.robot.foot_radius))
                inputs[:3], inputs[3] = goal, apex_in
            apex = apexes[leg]
            b, db, ddb, bz, dbz, ddbz = swing_profile(s, 0.0, c.horizontal_share, mode)
            d = goal - p0
            d[2] = 0.0
            up = np.array([0.0, 0.0, rise])
            h, dh, ddh = bump(s)
            z = (apex + c.touchdown_depth_m) * h - c.touchdown_depth_m * b
            dz = ((apex + c.touchdown_depth_m) * dh - c.touchdown_depth_m * db) / T
            ddz = ((apex + c.touchdown_depth_m) * ddh - c.touchdown_depth_m * ddb) / (T * T)
            foot_pos[leg] = p0 + b * d + z * normal
            foot_vel[leg] = db / T * d + dz * normal
            foot_acc[leg] = ddb / (T * T) * d + ddz * normal
            # the level change from lift-off to foothold
            foot_pos[leg] += bz * up
            foot_vel[leg] += dbz / T * up
            foot_acc[leg] += ddbz / (T * T) * up
            if s > 0.5 and state is not None:  # descending: a foot below its reference (landed early) stays there
                if feet_now is None:
                    feet_now = foot_contact_points(self.robot, state.q, normal)
                actual = normal @ (feet_now[leg] - self.ground_point)
                zr = normal @ (foot_pos[leg] - self.ground_point)
                if actual < zr and self.terrain.height_above(feet_now[leg])[0] < TERRAIN_TOUCH_M:
                    foot_pos[leg] += (actual - zr) * normal
                    foot_vel[leg] -= (normal @ foot_vel[leg]) * normal
                    foot_acc[leg] -= (normal @ foot_acc[leg]) * normal
        # the torso comes down and pitches where a support would be out of its leg's reach (controllers.gaits.leg_reach),
        # each swing's foothold judged from where the torso will be at its touchdown
        caps = reach_caps(pos + to_touchdown[:, None] * v_plane, Rh @ rot_y(self._pitch),
                          np.where(swinging[:, None], goals, feet), self._shoulders, self._reach)
        drop, tilt = reach_correction(pos[2], self._pitch, caps, self._shoulders)
        drop_rate = (drop - self._reach_drop) / TERRAIN_LEVEL_TAU_S
        tilt_rate = (tilt - self._reach_tilt) / TERRAIN_LEVEL_TAU_S
        self._reach_drop += gain * (drop - self._reach_drop)
        self._reach_tilt += gain * (tilt - self._reach_tilt)
        pos[2] -= self._reach_drop
        v_w[2] -= drop_rate
        R_ref = Rh @ rot_y(self._pitch + self._reach_tilt)
        f_min = np.minimum(np.full(4, c.f_min_N), f_max)
        w_ref = w_yaw + Rh[:, 1] * (pitch_rate + tilt_rate)
        support = np.where(swinging[:, None], goals, feet)
        normals = self.terrain.heights_and_normals(support[:, :2])[1]
        return Reference.trusted(tuple(stance), torso_pos=pos.copy(), torso_rot=R_ref.copy(), torso_vel=v_w,
                                 torso_acc=a_w, torso_angvel=w_ref, foot_pos=foot_pos, foot_vel=foot_vel,
                                 foot_acc=foot_acc, normals=normals, f_min_N=f_min, f_max_N=f_max)

    def _raibert_offset(self, v_meas: np.ndarray, v_cmd: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The Raibert foothold's offset from the hip (world) [m], the same for every leg of a tick: the measured base
        velocity ``v_meas`` in the plane times half the stance, the feedback ``k (v − v_cmd)`` towards the commanded
        ``v_cmd`` (world, in the plane) and the turn's centripetal term ``h / (2 g) v × w`` (``w``: the commanded yaw
        rate about the normal), clipped to ``max_step_m`` per axis."""
        c = self.config
        v = v_meas - self.normal * (self.normal @ v_meas)
        offset = v * c.stance_s / 2 + c.feedback_gain_s * (v - v_cmd) + (self._height / (2 * GRAVITY)) * cross3(v, w)
        return np.minimum(np.maximum(offset, -c.max_step_m), c.max_step_m)  # np.clip's arithmetic

    def _foothold(self, leg: int, Rh: np.ndarray, v_cmd: np.ndarray, offset: np.ndarray,
                  time_to_touchdown: float) -> np.ndarray:
        """The Raibert foothold of ``leg`` (world, on the ground plane) for a touchdown ``time_to_touchdown`` from
        now: its hip then (the torso reference moved on at the commanded ``v_cmd`` (world) and turned at the
        commanded yaw rate, from the heading ``Rh``) plus the tick's :meth:`_raibert_offset` ``offset``, and the
        leg's foothold adjustment."""
        R_td = Rh @ rot_z(self._vel_cmd[2] * time_to_touchdown)
        hip = self._pos + v_cmd * time_to_touchdown + R_td @ np.array([*self._hip_offsets[leg], 0.0])
        p = hip + offset
        p = p - self.normal * (self.normal @ (p - self.ground_point))
        dx, dy = self._leg_adj[leg, ADJ_DX], self._leg_adj[leg, ADJ_DY]
        if dx != 0.0 or dy != 0.0:  # the leg's foothold offset, along the heading frame's x and y
            p = p + Rh[:, 0] * dx + Rh[:, 1] * dy
        return p

    def _leg_apex(self, leg: int) -> float:
        """Leg ``leg``'s swing apex [m]: the configured apex plus its offset (:meth:`set_leg_adjustments`)."""
        d = self._leg_adj[leg, ADJ_APEX]
        return self.config.apex_m if d == 0.0 else self.config.apex_m + d


_STANCE_OF_CODE = tuple(tuple(bool(code >> leg & 1) for leg in range(4)) for code in range(16))
"""The stance flags of :func:`controllers.gaits.trot_reference.trot_plane_reference`'s 4-bit code."""


def plane_params(c: TrotConfig, height_along_normal_m: float, shift_m: np.ndarray | None = None) -> np.ndarray:
    """``c`` packed for :func:`controllers.gaits.trot_reference.trot_plane_reference` (layout ``P_*`` there);
    ``shift_m``: the torso's offset on a slope (:func:`gravity_shift`; None: none)."""
    shift = np.zeros(3) if shift_m is None else np.asarray(shift_m, dtype=float)
    return np.array([c.period_s, c.swing_s, c.stance_s, c.start_s, c.apex_m, c.horizontal_share, c.feedback_gain_s,
                     c.max_step_m, c.accel_mps2, c.yaw_accel_radps2, c.max_position_lead_m, c.unload_s,
                     c.touchdown_depth_m, c.f_min_N, c.f_max_N, height_along_normal_m, *shift, c.max_velocity_lead_mps],
                    dtype=float)


def gravity_shift(normal: np.ndarray, height_along_normal_m: float) -> np.ndarray:
    """The offset s (world) [m] from a torso ``height_along_normal_m`` above its support centre c along the plane's
    unit ``normal`` n to the point above c along gravity: c + h n + s = c + λ ẑ with s ⊥ n gives λ = h / n_z and
    s = h (ẑ / n_z − n), in the plane, uphill by h tan θ on a slope of θ (zero on flat ground). The trot's torso
    reference stands there, its footholds planned about c: the legs then stand along gravity and the CoM lies above
    the support centre instead of h sin θ downhill of it (on a 20° plane across the heading, 0.15 m of ANYmal B's
    0.19 m half stance width)."""
    n = np.asarray(normal, dtype=float)
    if n[0] == 0.0 and n[1] == 0.0:
        return np.zeros(3)
    return height_along_normal_m * (np.array([0.0, 0.0, 1.0]) / n[2] - n)


def trot_height(robot: RobotModel, config: TrotConfig) -> float:
    """The trot's base height above flat ground [m]: ``config.height_m``, or :data:`TROT_HEIGHT_SHARE` of the robot's
    standing height."""
    return TROT_HEIGHT_SHARE * robot.spec.standing_height_m if config.height_m is None else config.height_m


def start_height_ease(offset_m: float, since_reset_s: float, start_s: float) -> tuple[float, float, float]:
    """The torso's height offset from the trot's height, its rate and acceleration, ``since_reset_s`` into the trot
    [m, m/s, m/s²]: ``offset_m`` (where the torso stood at the reset) eased to zero over the start's stand of
    ``start_s``, o(x) = offset (1 − 3x² + 2x³) of x = since_reset / start (the compiled plane kernel's rule)."""
    if offset_m == 0.0 or start_s <= 0.0 or since_reset_s >= start_s:
        return 0.0, 0.0, 0.0
    x = max(since_reset_s / start_s, 0.0)
    return (offset_m * (1.0 - x * x * (3.0 - 2.0 * x)), -offset_m * 6.0 * x * (1.0 - x) / start_s,
            -offset_m * (6.0 - 12.0 * x) / (start_s * start_s))


def velocity_within_lead(v_cmd: np.ndarray, v_base: np.ndarray, normal: np.ndarray, lead_mps: float) -> np.ndarray:
    """The torso's reference velocity (world) [m/s]: the commanded ``v_cmd`` (in the plane of unit ``normal``) moved
    towards the measured base velocity ``v_base``'s component in that plane until they differ by at most ``lead_mps``
    (:attr:`TrotConfig.max_velocity_lead_mps`; ``v_cmd`` itself when they already do, or when the lead is infinite)."""
    if lead_mps == math.inf:
        return v_cmd
    e = v_cmd - (v_base - normal * (normal @ v_base))
    n = math.sqrt(e.dot(e))
    return v_cmd if n <= lead_mps else v_cmd - e * (1.0 - lead_mps / n)


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors: ``np.cross``'s arithmetic, bit for bit, without its axis handling (5 µs → 1 µs)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _world_base_velocity(state: RobotState) -> np.ndarray:
    """The base origin's linear velocity in world [m/s] (Pinocchio's v is in the base frame)."""
    R = pin.Quaternion(np.array(state.q[3:7])).toRotationMatrix()
    return R @ state.v[:3]
