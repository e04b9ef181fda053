"""Safety figures both learning envs report per policy step, measured on the simulation (not on a controller).

* torque-saturation ticks: control ticks in which some joint's torque reached the motor limit;
* friction-cone violation ticks: control ticks in which some foot's *measured* contact force reached the edge of the
  floor's friction cone, ‖f_t‖ ≥ ``CONE_EDGE_SHARE`` · μ_floor · f_n. MuJoCo's elliptic cone keeps every contact force
  inside the cone, so a force on its edge is a foot that slides (or is about to): the physical event a controller's
  friction constraints exist to prevent;
* the slip of loaded feet: tangential speed of a foot whose measured normal force exceeds ``CONTACT_N``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

CONE_EDGE_SHARE = 0.99
CONTACT_N = 20.0
"""A foot is loaded when its measured normal force exceeds this [N] (the trot's minimum load of a stance foot). A
foot lifting off drags on its last few newtons (3–8 N on the cone's edge for 10–20 ms at each lift-off of the
analytic trot, measured): that is unloading, not a stance foot losing its grip, and is not counted."""
SATURATION_SHARE = 0.999
"""A torque at ≥ this share of the motor limit is saturated."""


@njit(cache=True)
def measured_step_safety(taus, forces, foot_vel, normals, torque_limit, floor_mu):
    """Safety of the T control ticks of one policy step, in one compiled pass.

    Args:
        taus (T×12) [N·m] torques applied; forces (T×4×3) [N] measured contact force on each foot (world);
        foot_vel (T×4×3) [m/s] contact-point velocity of each foot; normals (4×3) ground normal under each foot;
        torque_limit [N·m]; floor_mu the floor's true friction coefficient.

    Returns ``(saturation_ticks, cone_violation_ticks, slip_max, slip_sum)`` (slip over loaded feet [m/s]).
    """
    T = taus.shape[0]
    saturated = 0
    violated = 0
    slip_max = 0.0
    slip_sum = 0.0
    for t in range(T):
        sat = False
        for j in range(taus.shape[1]):
            if abs(taus[t, j]) >= SATURATION_SHARE * torque_limit:
                sat = True
        if sat:
            saturated += 1
        bad = False
        for i in range(forces.shape[1]):
            n = normals[i]
            f = forces[t, i]
            fn = f[0] * n[0] + f[1] * n[1] + f[2] * n[2]
            if fn <= CONTACT_N:
                continue
            ft2 = 0.0
            vn = foot_vel[t, i, 0] * n[0] + foot_vel[t, i, 1] * n[1] + foot_vel[t, i, 2] * n[2]
            vt2 = 0.0
            for c in range(3):
                d = f[c] - fn * n[c]
                ft2 += d * d
                e = foot_vel[t, i, c] - vn * n[c]
                vt2 += e * e
            if np.sqrt(ft2) >= CONE_EDGE_SHARE * floor_mu * fn:
                bad = True
            vt = np.sqrt(vt2)
            slip_max = max(slip_max, vt)
            slip_sum += vt
        if bad:
            violated += 1
    return saturated, violated, slip_max, slip_sum
