"""The static walk's reference at one instant, evaluated in one compiled call (the gait's hot path).

:class:`controllers.gaits.static_walk.StaticWalkGait` plans in Python (footholds, CoM waypoints, lift-off
anchoring, which happen once per step); this kernel turns the current step and the CoM knots into the
torso and swing-foot references of one tick. It adds no rule of its own: the formulas are the ones
described in :mod:`controllers.gaits.static_walk` (quintic force ramps, quintic + bump swing, quintic Hermite CoM
with Catmull-Rom velocities, yaw from the commanded rate, height blend during start-up). Every velocity
and acceleration is the exact time derivative of its position (``tests/test_gait.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.gaits.geometry import rot_z
from controllers.gaits.trajectories import Z_LINEAR, bump, hermite_quintic, quintic, swing_profile

LAYOUT = (("torso_pos", 0, (3,)), ("torso_vel", 3, (3,)), ("torso_acc", 6, (3,)), ("torso_rot", 9, (3, 3)),
          ("torso_angvel", 18, (3,)), ("foot_pos", 21, (4, 3)), ("foot_vel", 33, (4, 3)), ("foot_acc", 45, (4, 3)),
          ("f_min_N", 57, (4,)), ("f_max_N", 61, (4,)))
"""(name, offset, shape) of each reference field in :func:`walk_reference`'s output."""
LAYOUT_SIZE = 65


PACKED_FIELDS = tuple((name, o, o + int(np.prod(shape)), shape) for name, o, shape in LAYOUT)
"""(name, start, stop, shape) of each field, for ``Reference.with_packed``."""


@njit(cache=True)
def com_reference(t, knot_t, knot_p, i):
    """CoM position, velocity and acceleration on segment ``i`` of the knots [m, m/s, m/s²] (terrain xy, and
    the torso's height offset when the knots have a third column).

    ``i < 0``: before the first knot (at rest there). Knot velocities are Catmull-Rom,
    (p_{j+1} − p_{j−1}) / (t_{j+1} − t_{j−1}), except at the first two knots (at rest at the start and
    when walking begins); the caller has planned knot i + 2.
    """
    d = knot_p.shape[1]
    if i < 0:
        return knot_p[0].copy(), np.zeros(d), np.zeros(d)
    v = np.zeros((2, d))
    for m in range(2):
        j = i + m
        if j > 1:
            v[m] = (knot_p[j + 1] - knot_p[j - 1]) / (knot_t[j + 1] - knot_t[j - 1])
    return hermite_quintic(t, knot_t[i], knot_t[i + 1], knot_p[i], knot_p[i + 1], v[0], v[1])


def walk_parameters(t0: float, start_s: float, unload_s: float, load_s: float, swing_s: float, f_min_N: float,
                    f_max_N: float, depth_m: float, yaw_rate: float, yaw0: float, height: float, z0: float) -> np.ndarray:
    """The constants of one planned walk as the ``params`` array of :func:`walk_reference` (SI units)."""
    return np.array([t0, start_s, unload_s, load_s, swing_s, f_min_N, f_max_N, depth_m, yaw_rate, yaw0, height, z0],
                    dtype=float)


@njit(cache=True)
def walk_reference(t, params, origin, Rt, com_offset_b, leg, t_lift, t_touch, start, target, apex, prev_leg,
                   prev_t_touch, knot_t, knot_p, segment, h_start=0.0, h_end=1.0, z_mode=0):
    """Torso position/velocity/acceleration, rotation and angular velocity, swing-foot position/velocity/
    acceleration (4×3 each) and normal-force bounds (4) at time ``t`` [s] (world frame, SI units), packed
    in one array as :data:`LAYOUT` says (``Reference.with_packed`` takes it with :data:`PACKED_FIELDS`).

    ``params`` holds the walk's constants, as :func:`walk_parameters` packs them: t0 (the gait's reset
    time) [s], start_s, unload_s, load_s, swing_s [s], f_min_N, f_max_N [N], touchdown depth [m], yaw rate
    [rad/s], initial yaw [rad], height [m] and initial base height z0 [m] (terrain frame).
    ``leg``, ``t_lift``, ``t_touch``, ``start``, ``target`` (terrain coordinates) and ``apex`` describe the
    current step, ``prev_leg`` (−1 if none) and ``prev_t_touch`` the previous one; ``segment`` is the CoM
    knot segment containing ``t`` (see :func:`com_reference`; knots with a third column lift the torso by it);
    ``h_start``, ``h_end``, ``z_mode``: the step's :func:`swing_profile`.
    """
    t0, start_s, unload_s, load_s, swing_s = params[0], params[1], params[2], params[3], params[4]
    f_min_N, f_max_N, depth_m, yaw_rate, yaw0, height, z0 = (params[5], params[6], params[7], params[8], params[9],
                                                            params[10], params[11])
    f_min = np.full(4, f_min_N)
    f_max = np.full(4, f_max_N)
    foot_pos = np.zeros((4, 3))
    foot_vel = np.zeros((4, 3))
    foot_acc = np.zeros((4, 3))
    # Unload before lift-off (down to a 1 N upper bound), load after the previous touchdown.
    if t_lift - unload_s <= t < t_lift:
        q = quintic((t_lift - t) / unload_s)[0]
        f_max[leg] = max(f_max_N * q, 1.0)
        f_min[leg] = min(f_min_N, f_max[leg]) * q
    if prev_leg >= 0 and prev_t_touch <= t < prev_t_touch + load_s:
        s = quintic((t - prev_t_touch) / load_s)[0]
        f_max[prev_leg] = f_min_N + (f_max_N - f_min_N) * s
        f_min[prev_leg] = f_min_N * s
    if t_lift <= t < t_touch:
        T = swing_s
        s, ds, dds, sz, dsz, ddsz = swing_profile((t - t_lift) / T, h_start, h_end, z_mode)
        b, db, ddb = bump((t - t_lift) / T)
        p = start + s * (target - start)
        v = ds * (target - start) / T
        a = dds * (target - start) / (T * T)
        if z_mode != Z_LINEAR:  # the level moves on its own blend
            dz = target[2] - start[2]
            p[2] = start[2] + sz * dz
            v[2] = dsz * dz / T
            a[2] = ddsz * dz / (T * T)
        p[2] += apex * b - depth_m * sz
        v[2] += (apex * db - depth_m * dsz) / T
        a[2] += (apex * ddb - depth_m * ddsz) / (T * T)
        foot_pos[leg] = origin + Rt @ p
        foot_vel[leg] = Rt @ v
        foot_acc[leg] = Rt @ a
    # Torso: CoM path → base origin, yaw from the commanded rate, height along the normal.
    com, com_v, com_a = com_reference(t, knot_t, knot_p, segment)
    started = t >= t0 + start_s
    yaw = yaw0 + yaw_rate * max(0.0, t - (t0 + start_s))
    R_des = Rt @ rot_z(yaw)
    pitch_rate = 0.0
    if com.shape[0] > 3:  # the torso pitches with the footholds' slope (stairs)
        c, sn = np.cos(com[3]), np.sin(com[3])
        R_des = R_des @ np.array([[c, 0.0, sn], [0.0, 1.0, 0.0], [-sn, 0.0, c]])
        pitch_rate = com_v[3]
    offset_t = Rt.T @ (R_des @ com_offset_b)
    T0 = max(start_s, 1e-3)
    s, ds, dds = quintic((t - t0) / T0)
    # The base origin is the CoM minus the body's CoM offset, which turns with the yaw: its rates are
    # w ẑ × offset and −w² offset (w the commanded yaw rate once walking has started).
    w = yaw_rate if started else 0.0
    base_t = np.array([com[0] - offset_t[0], com[1] - offset_t[1], z0 + s * (height - z0)])
    vel_t = np.array([com_v[0] + w * offset_t[1], com_v[1] - w * offset_t[0], ds / T0 * (height - z0)])
    acc_t = np.array([com_a[0] + w * w * offset_t[0], com_a[1] + w * w * offset_t[1], dds / T0 ** 2 * (height - z0)])
    if com.shape[0] > 2:  # the torso follows the footholds' level
        base_t[2] += com[2]
        vel_t[2] += com_v[2]
        acc_t[2] += com_a[2]
    omega = Rt @ np.array([0.0, 0.0, w])
    if pitch_rate != 0.0:
        omega = omega + Rt @ (rot_z(yaw) @ np.array([0.0, pitch_rate, 0.0]))
    # One flat buffer (boxing each returned array costs ~1 µs): see :data:`LAYOUT`.
    out = np.empty(LAYOUT_SIZE)
    out[0:3] = origin + Rt @ base_t
    out[3:6] = Rt @ vel_t
    out[6:9] = Rt @ acc_t
    out[9:18] = R_des.ravel()
    out[18:21] = omega
    out[21:33] = foot_pos.ravel()
    out[33:45] = foot_vel.ravel()
    out[45:57] = foot_acc.ravel()
    out[57:61] = f_min
    out[61:65] = f_max
    return out
