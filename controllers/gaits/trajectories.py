"""Smooth scalar profiles on s ∈ [0, 1] with zero velocity and acceleration at both ends (compiled: the
gaits evaluate them at every control tick)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def quintic(s: float) -> tuple[float, float, float]:
    """Minimum-jerk blend 10s³ − 15s⁴ + 6s⁵ and its first two derivatives with respect to s."""
    s = min(1.0, max(0.0, s))
    return (
        s**3 * (10 - 15 * s + 6 * s * s),
        30 * s * s * (1 - s) ** 2,
        60 * s * (1 - s) * (1 - 2 * s),
    )


@njit(cache=True)
def bump(s: float) -> tuple[float, float, float]:
    """64 s³ (1 − s)³: 0 at both ends, 1 at s = ½, zero velocity and acceleration at both ends."""
    s = min(1.0, max(0.0, s))
    return (
        64 * s**3 * (1 - s) ** 3,
        192 * s * s * (1 - s) ** 2 * (1 - 2 * s),
        384 * s * (1 - s) * (1 - 5 * s + 5 * s * s),
    )


@njit(cache=True)
def hermite_quintic(
    t: float, t0: float, t1: float, p0: np.ndarray, p1: np.ndarray, v0: np.ndarray, v1: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic from (p0, v0, a=0) at t0 to (p1, v1, a=0) at t1: position, velocity, acceleration at t."""
    T = t1 - t0
    s = min(1.0, max(0.0, (t - t0) / T))
    # Quintic Hermite basis (zero end accelerations).
    h0 = 1 - 10 * s**3 + 15 * s**4 - 6 * s**5
    h1 = s - 6 * s**3 + 8 * s**4 - 3 * s**5
    h2 = -4 * s**3 + 7 * s**4 - 3 * s**5
    h3 = 10 * s**3 - 15 * s**4 + 6 * s**5
    d0 = -30 * s**2 + 60 * s**3 - 30 * s**4
    d1 = 1 - 18 * s**2 + 32 * s**3 - 15 * s**4
    d2 = -12 * s**2 + 28 * s**3 - 15 * s**4
    d3 = 30 * s**2 - 60 * s**3 + 30 * s**4
    a0 = -60 * s + 180 * s**2 - 120 * s**3
    a1 = -36 * s + 96 * s**2 - 60 * s**3
    a2 = -24 * s + 84 * s**2 - 60 * s**3
    a3 = 60 * s - 180 * s**2 + 120 * s**3
    pos = h0 * p0 + h1 * T * v0 + h2 * T * v1 + h3 * p1
    vel = (d0 * p0 + d1 * T * v0 + d2 * T * v1 + d3 * p1) / T
    acc = (a0 * p0 + a1 * T * v0 + a2 * T * v1 + a3 * p1) / (T * T)
    return pos, vel, acc


Z_LINEAR, Z_EARLY, Z_LATE = 0, 1, 2
"""How a swing foot's height moves from its lift-off to its foothold level: with the horizontal blend (a flat step),
in the swing's first half (a step up: the foot is at the upper level before it crosses the edge), or in its second
half (a step down: it stays at the upper level until past the edge)."""


@njit(cache=True)
def swing_profile(sw, h_start, h_end, z_mode):
    """The swing's horizontal blend and its level blend at swing phase ``sw`` ∈ [0, 1], each (value, d/dsw,
    d²/dsw²): the horizontal quintic runs over [h_start, h_end] of the swing (the foot lifts before it moves and
    only descends after), the level's quintic as ``z_mode`` says (:data:`Z_LINEAR`: the horizontal blend itself).
    With (0, 1, Z_LINEAR) both are ``quintic(sw)`` exactly (the flat walk)."""
    if h_start == 0.0 and h_end == 1.0:
        sh, dsh, ddsh = quintic(sw)
    else:
        w = h_end - h_start
        q, dq, ddq = quintic((sw - h_start) / w)
        sh, dsh, ddsh = q, dq / w, ddq / (w * w)
    if z_mode == Z_EARLY:
        q, dq, ddq = quintic(2.0 * sw)
        return sh, dsh, ddsh, q, 2.0 * dq, 4.0 * ddq
    if z_mode == Z_LATE:
        q, dq, ddq = quintic(2.0 * sw - 1.0)
        return sh, dsh, ddsh, q, 2.0 * dq, 4.0 * ddq
    return sh, dsh, ddsh, sh, dsh, ddsh
