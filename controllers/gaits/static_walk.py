"""The static walk: a crawl that produces a :class:`~controllers.reference.Reference` at any time.

The static walk (a crawl) swings one leg at a time in the order LH, LF, RH, RF. Each leg's period is
a four-stance *shift* (the previous leg is loaded, the centre of mass moves, the next leg is unloaded
by ramping its normal-force bound to zero) followed by its *swing*. Everything is planned in world
coordinates from the commanded velocity when the gait is reset, as an open-loop schedule:

* the nominal body path integrates (vx, vy, yaw rate);
* each foothold is the leg's nominal offset at its touchdown pose, plus half the distance the body
  travels while that foot is in stance, so the feet stay centred under the hips on average;
* the centre of mass passes, at mid-swing of every leg, through a waypoint: the nominal path's point
  projected into the support triangle of the three stance feet shrunk by ``margin_m`` (projection
  along gravity); between waypoints it follows quintic Hermite segments (C², zero acceleration at
  the knots) with Catmull-Rom velocities;
* the swing foot starts where the foot actually is at lift-off (a rolling foot sphere moves its
  contact point by ~1–2 cm during stance) and follows a quintic in the ground plane and a
  ``64 s³(1−s)³`` bump of height ``apex_m`` along the normal: zero velocity and acceleration at
  lift-off and touchdown (docs/equations.md §9: a ``sin(π s)`` profile saturates the joints). The target
  ends only ``touchdown_depth_m`` below the ground: deeper targets cross the ground while the bump
  still descends fast (3 mm: 0.27 m/s) and the foot bounces (measured).

Terrain: a plane with normal ``n`` (a flat floor or the slope) through ``ground_point``; the
controller is told both (the paper sets the normal manually). Without ``ground_point`` the plane goes
through the robot's initial footprint, whose height is off by the feet's clearance and the reset's
noise (see :func:`footprint_origin`).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from controllers.dynamics.model import RobotModel
from controllers.gaits.commands import CommandEnvelope
from controllers.gaits.geometry import (
    TERRAIN_EDGE_MARGIN_M,
    foot_contact_points,
    footprint_origin,
    ground_plane_of,
    height_along_normal,
    project_into_triangle,
    rot_z,
    standing_height,
    terrain_rotation,
)
from controllers.gaits.trajectories import Z_EARLY, Z_LATE, Z_LINEAR, bump, swing_profile
from controllers.gaits.walk_reference import PACKED_FIELDS, walk_parameters, walk_reference
from controllers.reference import Reference
from controllers.robots.legs import LEGS, leg_index
from controllers.state import RobotState
from controllers.terrain import Terrain
from controllers.terrain.edges import safe_foothold

_FULL_STANCE = (True, True, True, True)
_SWING_STANCE = tuple(tuple(i != leg for i in range(4)) for leg in range(4))  # stance flags while ``leg`` swings


TERRAIN_CLEARANCE_M = 0.05
"""On terrain, the swing foot's contact point stays this far above the ground along its path [m]."""
TERRAIN_MAX_APEX_M = 0.25
TERRAIN_LEVEL_STEP_M = 0.02
"""A foothold this much higher or lower than the lift-off [m] is a step up or down (its level changes early or late)."""
TERRAIN_PITCH_SHARE = 1.0
"""On terrain the torso pitches by this share of the footholds' slope (front pair against hind pair)."""
TERRAIN_HORIZONTAL_WINDOW = (0.15, 0.8)
"""On terrain the foot moves along the ground only in this part of its swing: it lifts first and descends last."""

WALK_ENVELOPE = CommandEnvelope(vx_forward_mps=0.1, vx_backward_mps=0.05, vy_mps=0.05, yaw_rate_radps=0.15,
                                measured="20 s, no fall, reset seeds 0-4")
"""The static walk's measured command envelope. Its six corners and the midpoints of its edges walk 20 s without a
fall on reset seeds 0–4 (ANYmal B, floor μ 1; tests/test_paper_experiments.py walks them); beyond it the crawl
falls: pure forward 0.15 m/s on seeds 0 and 4, −0.15 m/s backward, 0.15 m/s with 0.02 m/s sideways and
0.05 rad/s (measured)."""


@dataclass(frozen=True)
class WalkConfig:
    """Static walking.

    Attributes:
        vx_mps, vy_mps: commanded velocity in the heading frame [m/s].
        yaw_rate_radps: commanded yaw rate [rad/s]. The command must lie in the measured envelope
            :data:`WALK_ENVELOPE` (ValueError otherwise).
        height_m: base height above flat ground [m], None for the robot's standing height; height_m·cos θ
            along the normal on a slope of θ.
        start_s: standing time before the first shift [s].
        shift_s: four-stance period per leg [s] (includes load and unload ramps).
        swing_s: swing duration [s].
        load_s, unload_s: normal-force ramp after touchdown / before lift-off [s].
        apex_m: swing apex height along the normal [m].
        margin_m: distance of the CoM waypoint inside the support triangle [m].
        touchdown_depth_m: the swing target ends this far below the ground, so the foot surely
            touches at the end of the swing [m].
        order: swing order.
        f_min_N, f_max_N: normal-force bounds of a loaded stance foot [N].
        beyond_envelope: accept commands outside :data:`WALK_ENVELOPE` (finite ones; for the sweeps that measure
            how far the walk goes).
    """

    vx_mps: float = 0.1
    vy_mps: float = 0.0
    yaw_rate_radps: float = 0.0
    height_m: float | None = None
    start_s: float = 0.5
    shift_s: float = 0.45
    swing_s: float = 0.35
    load_s: float = 0.1
    unload_s: float = 0.1
    apex_m: float = 0.08
    margin_m: float = 0.05
    touchdown_depth_m: float = 0.0015
    order: tuple[str, ...] = ("LH", "LF", "RH", "RF")
    f_min_N: float = 10.0
    f_max_N: float = 1000.0
    beyond_envelope: bool = False

    def __post_init__(self) -> None:
        if self.beyond_envelope:
            for name in ("vx_mps", "vy_mps", "yaw_rate_radps"):
                if not math.isfinite(getattr(self, name)):
                    raise ValueError(f"{name} must be finite, got {getattr(self, name)}")
        else:
            WALK_ENVELOPE.check("static walk", self.vx_mps, self.vy_mps, self.yaw_rate_radps)
        if not (self.shift_s > self.load_s + self.unload_s and self.swing_s > 0 and self.load_s >= 0 and self.unload_s > 0):
            raise ValueError(
                f"need shift_s > load_s + unload_s, swing_s > 0, unload_s > 0; got shift_s={self.shift_s}, "
                f"load_s={self.load_s}, unload_s={self.unload_s}, swing_s={self.swing_s}"
            )
        if sorted(self.order) != sorted(LEGS):
            raise ValueError(f"order must be a permutation of {LEGS}, got {self.order}")
        if self.height_m is not None and not 0.3 <= self.height_m <= 0.6:
            raise ValueError(f"height_m must be in [0.3, 0.6] m (or None: the robot's), got {self.height_m}")

    @property
    def leg_period_s(self) -> float:
        """Shift + swing [s]."""
        return self.shift_s + self.swing_s

    @property
    def cycle_s(self) -> float:
        """One swing of every leg [s]."""
        return 4 * self.leg_period_s


@dataclass
class _Step:
    leg: int
    t_lift: float
    t_touch: float
    start: np.ndarray  # lift-off contact point (3), terrain coordinates
    target: np.ndarray  # foothold (3), terrain coordinates
    anchored: bool = False  # start replaced by the measured foot position
    apex: float | None = None  # apex height latched at lift-off [m]
    h_start: float = 0.0  # the swing profile (walk_reference.swing_profile): flat ground keeps (0, 1, Z_LINEAR)
    h_end: float = 1.0
    z_mode: int = Z_LINEAR


class StaticWalkGait:
    """One leg at a time, the CoM inside the support triangle; see the module docstring."""

    def __init__(self, robot: RobotModel, config: WalkConfig | None = None, normal=(0.0, 0.0, 1.0),
                 ground_point=None, terrain: Terrain | None = None) -> None:
        """``terrain``: the ground (a :class:`controllers.terrain.Terrain`; the gait plans on its tangent plane,
        see :func:`ground_plane_of`). Without it, ``normal``: the ground's unit normal (world) and
        ``ground_point``: a point of the ground plane (world) [m], or None for the plane through the initial
        footprint (see :func:`footprint_origin`)."""
        self.robot = robot
        self.config = config or WalkConfig()
        self.normal, self.ground_point = ground_plane_of(terrain, normal, ground_point)
        self.Rt = terrain_rotation(self.normal)
        self._normals = np.tile(self.normal, (4, 1))
        self.terrain = terrain
        self.terrain_aware = terrain is not None and not terrain.constant_tangent_plane
        """Whether the walk plans on the terrain itself (stairs, blocks, height fields: see TERRAIN_* below) or on
        its tangent plane under the start (a plane: the flat floor and the slopes, as always)."""
        # The fields the walk never changes (normals; torso_angacc zero); walk_reference packs the others.
        self._packed_base = Reference.trusted((True,) * 4, torso_pos=np.zeros(3), torso_rot=np.eye(3),
                                              normals=self._normals)
        self._height = height_along_normal(standing_height(self.config, self.robot), self.normal)
        data = robot.create_data()
        self._com_offset_b = pin.centerOfMass(robot.model, data, robot.nominal_q) - robot.nominal_q[:3]
        self._planned = False
        self.apex_m = self.config.apex_m
        """Swing apex height [m] used by the next lift-off (a residual policy may change it)."""

    # --- planning --------------------------------------------------------------------------------
    def reset(self, state: RobotState) -> None:
        """Plan the schedule from the initial state (feet where they are, body at ``height_m``)."""
        c = self.config
        self._t0 = state.t
        feet_w = foot_contact_points(self.robot, state.q, self.normal)
        self._origin = footprint_origin(feet_w, self.normal, self.ground_point)
        to_t = lambda p: self.Rt.T @ (p - self._origin)  # noqa: E731  world → terrain coordinates
        self._feet0 = np.array([to_t(p) for p in feet_w])
        R0 = self.Rt.T @ pin.Quaternion(np.array(state.q[3:7])).toRotationMatrix()
        self._yaw0 = math.atan2(R0[1, 0], R0[0, 0])
        base_t = to_t(np.array(state.q[:3]))
        self._base0 = base_t
        # Nominal foot offsets from the body centre, in the heading frame.
        R_yaw0 = rot_z(self._yaw0)
        centre = self._feet0.mean(axis=0)
        self._offsets = np.array([R_yaw0.T @ (f - centre) for f in self._feet0])
        self._centre0 = centre.copy()
        self._centre0[2] = 0.0
        self._offsets[:, 2] = 0.0
        self._steps: list[_Step] = []
        self._knot_t: list[float] = []  # CoM knots: times (for bisection) and terrain-xy points
        self._knot_p: list[np.ndarray] = []
        self._knot_arrays: tuple[np.ndarray, np.ndarray] | None = None  # (times, points) for the kernel
        self._feet = self._feet0.copy()
        com_b = self._com_offset_b
        # CoM seen from the ground: projected along gravity onto the plane.
        self._com0 = base_t + (R0 @ com_b)
        self._com0[2] = 0.0
        centroid = self._feet0[:, :2].mean(axis=0)
        self._add_knot(self._t0, self._com0[:2].copy())
        self._add_knot(self._t0 + c.start_s, centroid - self._gravity_shift())
        self._planned_until = -1
        self._bases: dict[int, Reference] = {}  # per step: the reference's fixed fields with each foot's normal
        self._plan(4)
        self._walk_params = walk_parameters(self._t0, c.start_s, c.unload_s, c.load_s, c.swing_s, c.f_min_N, c.f_max_N,
                                            c.touchdown_depth_m, c.yaw_rate_radps, self._yaw0, self._height,
                                            float(self._base0[2]))
        self._planned = True

    def _add_knot(self, t: float, p: np.ndarray, level: float = 0.0, pitch: float = 0.0) -> None:
        """A CoM knot at ``t``: terrain xy ``p`` and, on terrain, the torso's level above the start [m] and its
        pitch [rad]."""
        self._knot_t.append(t)
        self._knot_p.append(np.r_[p[:2], level, pitch] if self.terrain_aware else p)

    def _nominal_pose(self, t: float) -> tuple[np.ndarray, float]:
        """Nominal body centre (terrain xy, z = 0) and yaw at time t (walking starts at start_s)."""
        c = self.config
        tau = max(0.0, t - (self._t0 + c.start_s))
        yaw = self._yaw0 + c.yaw_rate_radps * tau
        v = np.array([c.vx_mps, c.vy_mps, 0.0])
        if abs(c.yaw_rate_radps) < 1e-9:
            disp = rot_z(self._yaw0) @ v * tau
        else:
            w = c.yaw_rate_radps
            # ∫ Rz(yaw0 + w s) v ds
            a0, a1 = self._yaw0, yaw
            disp = np.array(
                [
                    (v[0] * (math.sin(a1) - math.sin(a0)) + v[1] * (math.cos(a1) - math.cos(a0))) / w,
                    (-v[0] * (math.cos(a1) - math.cos(a0)) + v[1] * (math.sin(a1) - math.sin(a0))) / w,
                    0.0,
                ]
            )
        return self._centre0 + disp, yaw

    def _gravity_shift(self) -> np.ndarray:
        """Offset from the CoM's normal projection to its projection along gravity (terrain xy) [m]."""
        g_t = self.Rt.T @ np.array([0.0, 0.0, -1.0])
        h = self._height + self._com_offset_b[2]
        return h * g_t[:2] / -g_t[2]

    def _step_times(self, k: int) -> tuple[float, float]:
        c = self.config
        t_lift = self._t0 + c.start_s + k * c.leg_period_s + c.shift_s
        return t_lift, t_lift + c.swing_s

    def _plan(self, upto: int) -> None:
        """Extend the schedule to step ``upto`` (footholds and CoM waypoints)."""
        c = self.config
        while self._planned_until < upto:
            k = self._planned_until + 1
            leg = leg_index(c.order[k % 4])
            t_lift, t_touch = self._step_times(k)
            centre, yaw = self._nominal_pose(t_touch)
            ahead = rot_z(yaw) @ np.array([c.vx_mps, c.vy_mps, 0.0]) * (c.cycle_s - c.swing_s) / 2
            target = centre + rot_z(yaw) @ self._offsets[leg] + ahead
            target[2] = 0.0
            step = _Step(leg=leg, t_lift=t_lift, t_touch=t_touch, start=self._feet[leg].copy(), target=target)
            if self.terrain_aware:
                self._place_on_terrain(step)
                target = step.target
            # CoM waypoint at mid-swing: nominal path pulled into the shrunk support triangle.
            t_mid = 0.5 * (t_lift + t_touch)
            nominal, _ = self._nominal_pose(t_mid)
            support = np.array([self._feet[j][:2] for j in range(4) if j != leg])
            shift = self._gravity_shift()
            waypoint = project_into_triangle(nominal[:2] + shift, support, c.margin_m) - shift
            self._feet[leg] = target
            self._add_knot(t_mid, waypoint, *self._footprint_level_and_pitch(yaw))
            self._steps.append(step)
            self._planned_until = k

    # --- evaluation ------------------------------------------------------------------------------
    def _com_segment(self, t: float) -> int:
        """Index of the CoM knot segment containing ``t`` (−1 before the first knot), planning ahead so
        that knot i + 2 exists (its Catmull-Rom velocity needs it); refreshes the knot arrays."""
        if t <= self._knot_t[0]:
            i = -1
        else:
            # Knots: start, end of start-up, then one per step at mid-swing; plan ahead as needed.
            while self._knot_t[-1] <= t:
                self._plan(self._planned_until + 1)
            i = bisect.bisect_right(self._knot_t, t) - 1
            if i + 2 >= len(self._knot_t):
                self._plan(self._planned_until + 1)
        if self._knot_arrays is None or self._knot_arrays[0].size != len(self._knot_t):
            self._knot_arrays = (np.array(self._knot_t), np.array(self._knot_p))
        return i

    def _current_step(self, t: float) -> tuple[int, _Step]:
        c = self.config
        k = max(0, int((t - self._t0 - c.start_s) // c.leg_period_s))
        self._plan(k + 4)
        return k, self._steps[k]

    def reference(self, t: float, state: RobotState | None = None) -> Reference:
        """The reference at time ``t`` [s]; ``state`` (optional) anchors a swing at the actual foot."""
        if not self._planned:
            raise RuntimeError("call reset(state) before reference(t)")
        Rt = self.Rt
        k, step = self._current_step(t)
        if state is not None and step.t_lift <= t < step.t_touch and not step.anchored:
            foot = foot_contact_points(self.robot, state.q, self.normal)[step.leg]
            step.start = Rt.T @ (foot - self._origin)
            step.anchored = True
        if step.apex is None and step.t_lift <= t:
            step.apex = self._terrain_apex(step) if self.terrain_aware else self.apex_m
        prev = self._steps[k - 1] if k >= 1 else None
        segment = self._com_segment(t)
        buffer = walk_reference(
            t, self._walk_params, self._origin, Rt, self._com_offset_b, step.leg, step.t_lift, step.t_touch, step.start,
            step.target, 0.0 if step.apex is None else step.apex, -1 if prev is None else prev.leg,
            0.0 if prev is None else prev.t_touch, *self._knot_arrays, segment, step.h_start, step.h_end, step.z_mode,
        )
        stance = _SWING_STANCE[step.leg] if step.t_lift <= t < step.t_touch else _FULL_STANCE
        base = self._terrain_base(k) if self.terrain_aware else self._packed_base
        return base.with_packed(stance, buffer, PACKED_FIELDS)

    # --- terrain -----------------------------------------------------------------------------------
    def _world(self, p_t: np.ndarray) -> np.ndarray:
        return self._origin + self.Rt @ p_t

    def _place_on_terrain(self, step: _Step) -> None:
        """Step ``step``'s foothold on the terrain: at least TERRAIN_EDGE_MARGIN_M from an edge, on the surface
        (terrain coordinates), and its swing profile (lift, then move, then descend; the level changes before an
        edge going up, after it going down)."""
        p = self._world(step.target)
        xy = safe_foothold(self.terrain, p[:2], TERRAIN_EDGE_MARGIN_M + self.robot.foot_radius)
        h = self.terrain.height(float(xy[0]), float(xy[1]))
        step.target = self.Rt.T @ (np.array([xy[0], xy[1], h]) - self._origin)
        rise = step.target[2] - step.start[2]
        step.z_mode = Z_EARLY if rise > TERRAIN_LEVEL_STEP_M else Z_LATE if rise < -TERRAIN_LEVEL_STEP_M else Z_LINEAR
        step.h_start, step.h_end = TERRAIN_HORIZONTAL_WINDOW

    def _footprint_level_and_pitch(self, yaw: float) -> tuple[float, float]:
        """The footholds' mean level [m] and the pitch of the line from the hind pair's mean to the front pair's
        along the heading [rad] (nose up is negative about y): what the torso follows on terrain."""
        level = float(np.mean(self._feet[:, 2]))
        front = self._feet[[0, 2]].mean(axis=0)  # LF, RF
        hind = self._feet[[1, 3]].mean(axis=0)  # LH, RH
        d = rot_z(yaw).T @ (front - hind)
        return level, -math.atan2(d[2], max(d[0], 1e-3)) * TERRAIN_PITCH_SHARE

    def _terrain_apex(self, step: _Step) -> float:
        """The swing apex [m] that keeps the foot TERRAIN_CLEARANCE_M above the ground along its path (sampled on
        the profile the kernel follows), at least the walk's ``apex_m`` and at most TERRAIN_MAX_APEX_M."""
        need = self.apex_m
        for sw in np.linspace(0.05, 0.95, 37):
            sh, _, _, sz, _, _ = swing_profile(sw, step.h_start, step.h_end, step.z_mode)
            p = step.start + sh * (step.target - step.start)
            if step.z_mode != Z_LINEAR:
                p[2] = step.start[2] + sz * (step.target[2] - step.start[2])
            w = self._world(p)
            ground = self.terrain.height(float(w[0]), float(w[1])) - self._origin[2]
            b = bump(sw)[0]
            if ground > p[2] + 0.005 and b > 0.05:  # the ground pokes above the foot's level path: clear it
                need = max(need, (ground + TERRAIN_CLEARANCE_M - p[2]) / b)
        return min(need, TERRAIN_MAX_APEX_M)

    def _terrain_base(self, k: int) -> Reference:
        """The reference's fixed fields for step ``k`` with each foot's own ground normal (at its foothold)."""
        cached = self._bases.get(k)
        if cached is not None:
            return cached
        if len(self._bases) > 16:
            self._bases.clear()
        feet = self._feet_at_step(k)
        normals = np.array([self.terrain.normal(*self._world(f)[:2]) for f in feet])
        base = Reference.trusted((True,) * 4, torso_pos=np.zeros(3), torso_rot=np.eye(3), normals=normals)
        self._bases[k] = base
        return base

    def _feet_at_step(self, k: int) -> np.ndarray:
        """Where each foot stands (its latest foothold, terrain coordinates) once step ``k`` has landed."""
        feet = self._feet0.copy()
        for step in self._steps[:k + 1]:
            feet[step.leg] = step.target
        return feet

    def phase(self, t: float) -> float:
        """Gait-cycle phase in [0, 1) at time t (0 before walking starts)."""
        tau = t - self._t0 - self.config.start_s
        return 0.0 if tau < 0 else (tau / self.config.cycle_s) % 1.0

