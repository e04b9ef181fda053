"""The trot's reference at one instant on a plane (the flat floor, a slope), evaluated in one compiled call.

:class:`controllers.gaits.trot.TrotGait` keeps its mutable state in one float64 vector (layout :data:`MEM`) and, on a
plane, hands it to :func:`trot_plane_reference`, which advances it to ``t`` and writes the reference packed as
:data:`controllers.gaits.walk_reference.LAYOUT`. The rules are the trot's (its module docstring): the rate-limited command
integrated into the torso reference (kept within the lead limits of the measured torso's position and velocity, on
the plane at the trot's height), the schedule of the diagonal pairs with the normal-force ramps, the Raibert footholds replanned every tick,
the quintic + bump swing along the plane's normal, and the early-touchdown rule of a descending foot. On other
terrain the gait plans in Python (terrain queries per foot); the schedule functions here serve both.

Products are written as loops (no BLAS): the results differ from NumPy's in the last bits only
(``tests/test_trot.py`` replays a recorded drive of the NumPy implementation this replaced, to 1e-10).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.dynamics.linalg import mm_into, mv_into
from controllers.gaits.geometry import rot_z
from controllers.gaits.trajectories import Z_LINEAR, bump, swing_profile
from controllers.gaits.walk_reference import LAYOUT_SIZE

GRAVITY = 9.81

# The gait's state vector.
(MEM_VEL_CMD, MEM_YAW, MEM_POS, MEM_T_LAST, MEM_T0, MEM_FEET, MEM_LIFTOFF, MEM_SWINGING, MEM_STOPPED_AT, MEM_SWING_ADJ,
 MEM_SHIFT0, MEM_HEIGHT_EASE) = (0, 3, 4, 7, 8, 9, 21, 33, 37, 38, 42, 43)
MEM_SIZE = 44
"""(vx, vy, yaw rate) rate-limited command [m/s, rad/s]; heading yaw [rad]; torso reference position (world) [m];
the latest reference's time [s]; the clock's origin [s]; where each foot stands (4×3, world) [m]; where each swing
lifted off (4×3) [m]; swinging flags (1.0 / 0.0); the time the trot stopped [s] (NaN: not stopped); each leg's
swing-duration offset [s], latched at its lift-off from column :data:`ADJ_SWING_S` of the leg adjustments (0: the
configured swing); the share of the slope's torso offset P_SHIFT the torso stood at when the gait reset (0: on the
support's normal line, 1: above the support along gravity); the torso's height along the normal at the reset less
the trot's height [m], eased to zero over the start's stand (:func:`controllers.gaits.trot.start_height_ease`)."""

ADJ_DX, ADJ_DY, ADJ_APEX, ADJ_SWING_S = range(4)
ADJ_SIZE = 4
"""The per-leg adjustments (4 × ADJ_SIZE, :meth:`controllers.gaits.trot.TrotGait.set_leg_adjustments`): the foothold
offset along the heading frame's x and y [m], the swing apex offset [m], the swing-duration offset [s]. All zero: the
analytic trot, bit for bit (no arithmetic is done with a zero row)."""

# The trot's parameters (TrotConfig and the gait's plane), one float64 vector.
(P_PERIOD, P_SWING, P_STANCE, P_START, P_APEX, P_HSHARE, P_K, P_MAX_STEP, P_ACCEL, P_YAW_ACCEL, P_MAX_LEAD, P_UNLOAD,
 P_TD_DEPTH, P_F_MIN, P_F_MAX, P_HEIGHT, P_SHIFT) = range(17)
P_MAX_VEL_LEAD = 19
P_SIZE = 20
"""P_SHIFT … P_SHIFT + 2: the torso's offset from its support centre's normal line on a slope (world) [m]
(:func:`controllers.gaits.trot.gravity_shift`), reached over the start's stand; zero on flat ground. P_MAX_VEL_LEAD:
how far the torso's reference velocity may differ from the measured base velocity in the plane [m/s] (inf: no
limit; :func:`controllers.gaits.trot.velocity_within_lead`)."""

PAIR_OFFSET_SHARE = np.array([0.0, 0.5, 0.5, 0.0])
"""Each leg's lift-off in the cycle, as a share of the period (LF + RH at 0, LH + RF at ½)."""


@njit(cache=True)
def leg_swing_time(tc, offset, period, swing):
    """How long a leg with lift-off ``offset`` [s] into each cycle has been swinging, ``tc`` [s] into the trot;
    −1 when it is in stance (before its first lift-off, or after touchdown)."""
    if tc < 0.0:
        return -1.0
    ts = (tc - offset) % period
    if tc - offset < 0.0:
        return -1.0
    return ts if ts < swing else -1.0


@njit(cache=True)
def stance_force_bound(tc, offset, period, swing, unload, f_max):
    """A stance leg's normal-force bound [N], ``tc`` [s] into the trot: ``f_max`` ramped to 0 over ``unload`` [s]
    before its lift-off and up over ``unload`` after its touchdown."""
    if tc < -unload:
        return f_max
    ts = (tc - offset) % period  # time since the leg's latest lift-off (mod period)
    to_liftoff = period - ts
    since_touchdown = ts - swing
    if tc - offset < 0.0:  # before its first lift-off
        to_liftoff = offset - tc
        since_touchdown = np.inf
    scale = min(1.0, to_liftoff / unload, since_touchdown / unload)
    return max(0.0, scale) * f_max


@njit(cache=True)
def _mat_mat(A, B):
    C = np.empty((3, 3))
    mm_into(A, B, C)
    return C


@njit(cache=True)
def _mat_vec(R, x, y, z, out):
    mv_into(R, np.array([x, y, z]), out)


@njit(cache=True)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def _dot_diff(n, a, b):
    """n · (a − b)."""
    return n[0] * (a[0] - b[0]) + n[1] * (a[1] - b[1]) + n[2] * (a[2] - b[2])


@njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def leg_swing_duration(mem, P, leg):
    """Leg ``leg``'s swing duration [s]: the configured swing plus the offset latched at its latest lift-off."""
    return P[P_SWING] + mem[MEM_SWING_ADJ + leg]


@njit(cache=True)
def feet_needed(mem, P, t):
    """Whether :func:`trot_plane_reference` at ``t`` reads the measured feet: a leg lifts off, or a swing foot is in
    its descending half (the early-touchdown rule). The caller then passes their contact points."""
    if not np.isnan(mem[MEM_STOPPED_AT]):
        return False
    tc = t - mem[MEM_T0] - P[P_START]
    for leg in range(4):
        swing = leg_swing_duration(mem, P, leg)
        ts = leg_swing_time(tc, PAIR_OFFSET_SHARE[leg] * P[P_PERIOD], P[P_PERIOD], swing)
        if ts >= 0.0 and (mem[MEM_SWINGING + leg] == 0.0 or ts / swing > 0.5):
            return True
    return False


@njit(cache=True)
def raibert_foothold(mem, P, leg, Rh, v_meas, time_to_touchdown, normal, ground_point, hip_offsets, leg_adj, out):
    """The Raibert foothold of ``leg`` on the plane (world) [m] for a touchdown ``time_to_touchdown`` [s] from now:
    p = p_hip + v T_st / 2 + k (v − v_cmd) + (h / 2g)(v × ω_cmd), the offset clipped to ±max_step per axis; p_hip
    is the hip's nominal foot position at touchdown (heading turned by the yaw command over the rest of the swing),
    v the measured base velocity in the plane; then the leg's foothold offset ``leg_adj[leg, ADJ_DX:ADJ_DY + 1]``
    along the heading frame's x and y (in the plane). Written to ``out``."""
    vel = mem[MEM_VEL_CMD:MEM_VEL_CMD + 3]
    pos = mem[MEM_POS:MEM_POS + 3]
    v_cmd = np.empty(3)
    _mat_vec(Rh, vel[0], vel[1], 0.0, v_cmd)
    R_td = _mat_mat(Rh, rot_z(vel[2] * time_to_touchdown))
    hip = np.empty(3)
    _mat_vec(R_td, hip_offsets[leg, 0], hip_offsets[leg, 1], 0.0, hip)
    nv = _dot(normal, v_meas)
    v = np.empty(3)
    w = np.empty(3)
    for i in range(3):
        v[i] = v_meas[i] - normal[i] * nv
        w[i] = Rh[i, 2] * vel[2]
    vxw = np.empty(3)
    _cross(v, w, vxw)
    lean = P[P_HEIGHT] / (2 * GRAVITY)
    for i in range(3):
        offset = v[i] * P[P_STANCE] / 2 + P[P_K] * (v[i] - v_cmd[i]) + lean * vxw[i]
        offset = min(max(offset, -P[P_MAX_STEP]), P[P_MAX_STEP])
        out[i] = pos[i] + v_cmd[i] * time_to_touchdown + hip[i] + offset
    off = _dot_diff(normal, out, ground_point)
    for i in range(3):
        out[i] -= normal[i] * off
    dx, dy = leg_adj[leg, ADJ_DX], leg_adj[leg, ADJ_DY]
    if dx != 0.0 or dy != 0.0:  # the heading frame's x and y lie in the plane
        for i in range(3):
            out[i] += Rh[i, 0] * dx + Rh[i, 1] * dy


@njit(cache=True)
def trot_plane_reference(mem, P, Rt, normal, ground_point, hip_offsets, command, stop_requested, t, have_state,
                         base_pos, quat_xyzw, v_lin_body, feet_now, leg_adj):
    """Advance the trot's state ``mem`` to ``t`` [s] and return (the reference packed as
    :data:`controllers.gaits.walk_reference.LAYOUT`, the stance as a 4-bit code: bit ``leg`` set for a stance foot).

    ``leg_adj`` (4 × :data:`ADJ_SIZE`): the per-leg adjustments; a swing's duration offset is latched at its lift-off,
    the foothold and apex offsets act at once (the foothold is replanned every tick anyway).

    ``have_state``: the measured base position, orientation (x, y, z, w) and linear velocity (base frame) are given;
    ``feet_now`` (4×3): the feet's contact points, read where :func:`feet_needed` said so."""
    out = np.zeros(LAYOUT_SIZE)
    vel = mem[MEM_VEL_CMD:MEM_VEL_CMD + 3]
    pos = mem[MEM_POS:MEM_POS + 3]
    dt = max(0.0, t - mem[MEM_T_LAST])
    mem[MEM_T_LAST] = t
    trotting = t - mem[MEM_T0] >= P[P_START]
    acc = np.zeros(3)
    if dt > 0:  # the command, rate-limited
        for i in range(3):
            target = command[i] if trotting else 0.0
            lim = (P[P_YAW_ACCEL] if i == 2 else P[P_ACCEL]) * dt
            acc[i] = min(max(target - vel[i], -lim), lim) / dt
    for i in range(3):
        vel[i] = vel[i] + acc[i] * dt
    mem[MEM_YAW] += vel[2] * dt
    Rh = _mat_mat(Rt, rot_z(mem[MEM_YAW]))  # heading frame in world (z along the normal)
    v_w = np.empty(3)
    _mat_vec(Rh, vel[0], vel[1], 0.0, v_w)
    a_w = np.empty(3)
    _mat_vec(Rh, acc[0], acc[1], 0.0, a_w)
    w_ref = np.empty(3)
    for i in range(3):
        w_ref[i] = Rh[i, 2] * vel[2]
    wxv = np.empty(3)
    _cross(w_ref, v_w, wxv)
    v_meas = v_w.copy()
    if have_state:  # the base origin's velocity in world (the state's is in the base frame)
        x, y, z, w = quat_xyzw[0], quat_xyzw[1], quat_xyzw[2], quat_xyzw[3]
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        _mat_vec(R, v_lin_body[0], v_lin_body[1], v_lin_body[2], v_meas)
    v_ref = v_w.copy()
    if have_state and P[P_MAX_VEL_LEAD] < np.inf:  # the reference velocity within the lead of the measured one
        nv = _dot(normal, v_meas)
        e = np.empty(3)
        for i in range(3):
            e[i] = v_w[i] - (v_meas[i] - normal[i] * nv)
        ne = np.sqrt(_dot(e, e))
        if ne > P[P_MAX_VEL_LEAD]:
            for i in range(3):
                v_ref[i] = v_w[i] - e[i] * (1.0 - P[P_MAX_VEL_LEAD] / ne)
    for i in range(3):
        a_w[i] += wxv[i]
        pos[i] = pos[i] + v_ref[i] * dt
    # On a slope the torso stands above its support centre along gravity: the offset P_SHIFT from the support's
    # normal line, eased in over the start's stand from the share the torso stood at (r = r0 + (1 − r0)(3x² − 2x³) of
    # x = time into the stand / its length).
    shifted = P[P_SHIFT] != 0.0 or P[P_SHIFT + 1] != 0.0 or P[P_SHIFT + 2] != 0.0
    r = dr = ddr = 0.0
    if shifted:
        x = min(max((t - mem[MEM_T0]) / P[P_START], 0.0), 1.0) if P[P_START] > 0 else 1.0
        r0 = mem[MEM_SHIFT0]  # where the torso stood at the reset, eased from there to the whole offset
        r = r0 + (1.0 - r0) * x * x * (3.0 - 2.0 * x)
        if 0.0 < x < 1.0:
            dr = (1.0 - r0) * 6.0 * x * (1.0 - x) / P[P_START]
            ddr = (1.0 - r0) * (6.0 - 12.0 * x) / (P[P_START] * P[P_START])
    if have_state:  # the reference never runs more than max_position_lead_m ahead of the torso
        lead = np.empty(3)
        for i in range(3):
            lead[i] = pos[i] - base_pos[i]
            if shifted:
                lead[i] += r * P[P_SHIFT + i]
        nl = _dot(normal, lead)
        for i in range(3):
            lead[i] -= normal[i] * nl
        n = np.sqrt(_dot(lead, lead))
        if n > P[P_MAX_LEAD]:
            for i in range(3):
                pos[i] = pos[i] - lead[i] * (1.0 - P[P_MAX_LEAD] / n)
    gap = _dot_diff(normal, pos, ground_point) - P[P_HEIGHT]
    for i in range(3):
        pos[i] = pos[i] - normal[i] * gap  # on the plane at the trot's height
    period, swing = P[P_PERIOD], P[P_SWING]
    tc = t - mem[MEM_T0] - P[P_START]
    if stop_requested and np.isnan(mem[MEM_STOPPED_AT]) and vel[0] == 0.0 and vel[1] == 0.0 and vel[2] == 0.0:
        quiet = True  # no leg swinging, none about to: the stop happens in a four-foot phase
        for leg in range(4):
            if mem[MEM_SWINGING + leg] != 0.0 or leg_swing_time(tc, PAIR_OFFSET_SHARE[leg] * period, period,
                                                                leg_swing_duration(mem, P, leg)) >= 0.0:
                quiet = False
        if quiet:
            mem[MEM_STOPPED_AT] = t
    stopped = not np.isnan(mem[MEM_STOPPED_AT])
    stance_code = 0
    foot_pos = out[21:33].reshape(4, 3)
    foot_vel = out[33:45].reshape(4, 3)
    foot_acc = out[45:57].reshape(4, 3)
    goal = np.empty(3)
    d = np.empty(3)
    for leg in range(4):
        offset = PAIR_OFFSET_SHARE[leg] * period
        if stopped:
            out[61 + leg] = P[P_F_MAX]
            stance_code |= 1 << leg
            continue
        swing = leg_swing_duration(mem, P, leg)
        ts = leg_swing_time(tc, offset, period, swing)
        sw = MEM_SWINGING + leg
        if ts < 0.0:
            if mem[sw] != 0.0:  # touched down: it stands where it landed
                mem[sw] = 0.0
                raibert_foothold(mem, P, leg, Rh, v_meas, 0.0, normal, ground_point, hip_offsets, leg_adj,
                                 mem[MEM_FEET + 3 * leg:MEM_FEET + 3 * leg + 3])
            out[61 + leg] = stance_force_bound(tc, offset, period, swing, P[P_UNLOAD], P[P_F_MAX])
            stance_code |= 1 << leg
            continue
        p0 = mem[MEM_LIFTOFF + 3 * leg:MEM_LIFTOFF + 3 * leg + 3]
        if mem[sw] == 0.0:  # lift-off: the swing starts where the foot is; its duration offset is latched
            mem[sw] = 1.0
            for i in range(3):
                p0[i] = feet_now[leg, i] if have_state else mem[MEM_FEET + 3 * leg + i]
            if mem[MEM_SWING_ADJ + leg] != leg_adj[leg, ADJ_SWING_S]:
                mem[MEM_SWING_ADJ + leg] = leg_adj[leg, ADJ_SWING_S]
                swing = leg_swing_duration(mem, P, leg)
        out[61 + leg] = 0.0
        s = ts / swing
        raibert_foothold(mem, P, leg, Rh, v_meas, swing - ts, normal, ground_point, hip_offsets, leg_adj, goal)
        b, db, ddb, _, _, _ = swing_profile(s, 0.0, P[P_HSHARE], Z_LINEAR)
        for i in range(3):
            d[i] = goal[i] - p0[i]
        nd = _dot(normal, d)
        for i in range(3):
            d[i] -= normal[i] * nd  # in the ground plane
        h, dh, ddh = bump(s)
        apex = P[P_APEX]
        if leg_adj[leg, ADJ_APEX] != 0.0:
            apex = apex + leg_adj[leg, ADJ_APEX]
        high = apex + P[P_TD_DEPTH]
        z = high * h - P[P_TD_DEPTH] * b
        dz = (high * dh - P[P_TD_DEPTH] * db) / swing
        ddz = (high * ddh - P[P_TD_DEPTH] * ddb) / (swing * swing)
        for i in range(3):
            foot_pos[leg, i] = p0[i] + b * d[i] + z * normal[i]
            foot_vel[leg, i] = db / swing * d[i] + dz * normal[i]
            foot_acc[leg, i] = ddb / (swing * swing) * d[i] + ddz * normal[i]
        if s > 0.5 and have_state:  # descending: a foot below its reference (landed early) stays there
            actual = _dot_diff(normal, feet_now[leg], ground_point)
            zr = _dot_diff(normal, foot_pos[leg], ground_point)
            if actual < zr:
                nv = _dot(normal, foot_vel[leg])
                na = _dot(normal, foot_acc[leg])
                for i in range(3):
                    foot_pos[leg, i] += (actual - zr) * normal[i]
                    foot_vel[leg, i] -= nv * normal[i]
                    foot_acc[leg, i] -= na * normal[i]
    for leg in range(4):
        out[57 + leg] = min(P[P_F_MIN], out[61 + leg])
    out[0:3] = pos
    out[3:6] = v_ref
    out[6:9] = a_w
    if shifted:
        for i in range(3):
            out[i] += r * P[P_SHIFT + i]
            out[3 + i] += dr * P[P_SHIFT + i]
            out[6 + i] += ddr * P[P_SHIFT + i]
    ease = mem[MEM_HEIGHT_EASE]
    if ease != 0.0 and P[P_START] > 0.0 and t - mem[MEM_T0] < P[P_START]:  # from where the torso stood at the reset
        x = max((t - mem[MEM_T0]) / P[P_START], 0.0)
        o = ease * (1.0 - x * x * (3.0 - 2.0 * x))
        do = -ease * 6.0 * x * (1.0 - x) / P[P_START]
        ddo = -ease * (6.0 - 12.0 * x) / (P[P_START] * P[P_START])
        for i in range(3):
            out[i] += o * normal[i]
            out[3 + i] += do * normal[i]
            out[6 + i] += ddo * normal[i]
    out[9:18] = Rh.ravel()
    out[18:21] = w_ref
    return out, stance_code
