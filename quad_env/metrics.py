"""Metrics of a rollout, as pure functions of a :class:`~quad_env.eval.driver.RolloutLog`."""

from __future__ import annotations

import numpy as np
from numba import njit


def rmse(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """Root mean square along ``axis``."""
    x = np.asarray(x, dtype=float)
    return np.sqrt(np.mean(x * x, axis=axis)) if x.size else np.full(x.shape[1:], np.nan)


def uniform_normal(normals: np.ndarray) -> np.ndarray | None:
    """The one normal (3) when every row of ``normals`` (…×3) is the same (a plane, every foot, every tick),
    else None."""
    flat = np.asarray(normals, dtype=float).reshape(-1, 3)
    return flat[0] if (flat == flat[0]).all() else None


def normal_components(x: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """n · x of vectors ``x`` (…×3) with the ground normals ``normals`` under them (…×3, broadcast with x)."""
    n = uniform_normal(normals)
    return x @ n if n is not None else np.einsum("...i,...i->...", x, normals)


def normal_and_tangential(forces: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normal component and tangential magnitude of contact forces (…×3) [N] on the ground whose unit normal
    under each force is ``normals`` (…×3, broadcast with ``forces``: per foot and tick, as the gait's
    references give them, ``RolloutLog.normals``)."""
    n = uniform_normal(normals)
    if n is None:
        n = np.asarray(normals, dtype=float)
        fn = np.einsum("...i,...i->...", forces, n)
    else:
        fn = forces @ n
    return fn, np.linalg.norm(forces - fn[..., None] * n, axis=-1)


def friction_ratios(forces: np.ndarray, stance: np.ndarray, normals: np.ndarray, min_normal_N: float = 5.0) -> np.ndarray:
    """Tangential / normal force of every stance foot and tick with a normal force above ``min_normal_N``.

    Args:
        forces: measured contact forces (T×4×3) [N]; stance: (T×4) flags; normals: the ground normal under
        each foot (T×4×3).
    """
    fn, ft = normal_and_tangential(forces, normals)
    mask = stance.astype(bool) & (fn > min_normal_N)
    return ft[mask] / fn[mask]


def at_friction_cone(forces: np.ndarray, stance: np.ndarray, normals: np.ndarray, mu: float, share: float = 0.99,
                     min_normal_N: float = 5.0) -> np.ndarray:
    """Flags (T×4): a stance foot with a normal force above ``min_normal_N`` whose tangential force is at
    least ``share`` of ``mu`` times its normal force (at the edge of a cone of coefficient ``mu``)."""
    fn, ft = normal_and_tangential(forces, normals)
    return stance.astype(bool) & (fn > min_normal_N) & (ft >= share * mu * fn)


def max_friction_ratio_per_tick(forces: np.ndarray, stance: np.ndarray, normals: np.ndarray,
                                min_normal_N: float = 5.0) -> np.ndarray:
    """Largest tangential / normal force ratio over the loaded stance feet at each tick (T); 0 when none."""
    fn, ft = normal_and_tangential(forces, normals)
    ok = stance.astype(bool) & (fn > min_normal_N)
    ratio = np.where(ok, ft / np.maximum(fn, min_normal_N), 0.0)
    return ratio.max(axis=1) if ratio.size else np.zeros(0)


def _held_stance(stance: np.ndarray) -> np.ndarray:
    """Stance flags that were also set at the tick before (the touchdown tick belongs to the swing)."""
    st = stance.astype(bool)
    held = st.copy()
    held[1:] &= st[:-1]
    if held.size:
        held[0] = False
    return held


def tangential_speeds(foot_vel: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Speed of each contact point in the ground plane (T×4) [m/s].

    The normal component is left out on purpose: MuJoCo's soft contacts let a foot sink a few
    millimetres when its load grows, which is not slip.
    """
    return normal_and_tangential(foot_vel, normals)[1]


def stance_slip_speeds(foot_vel: np.ndarray, stance: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Tangential speed of each foot at every tick where the gait says it is (and was) in stance [m/s]."""
    return tangential_speeds(foot_vel, normals)[_held_stance(stance)]


def settled_stance_slip_speeds(t: np.ndarray, foot_vel: np.ndarray, stance: np.ndarray, normals: np.ndarray,
                               dt: float, after_s: float = 0.02, from_s: float = 0.25) -> np.ndarray:
    """Tangential speeds of stance feet [m/s] at the ticks that lie more than ``after_s`` into a foot's stance (the
    touchdown impact excluded, as the trot and terrain issues measure slip) and from ``from_s`` on (the reset's
    settling excluded)."""
    st = np.asarray(stance, dtype=bool)
    settled = st.copy()
    k = max(1, int(round(after_s / dt)))
    for j in range(1, k + 1):
        settled[j:] &= st[:-j]
    settled[:k] = False
    settled[np.asarray(t) < from_s] = False
    return stance_slip_speeds(foot_vel, settled, normals)


def stance_slip_distances(foot_vel: np.ndarray, stance: np.ndarray, dt: float, normals: np.ndarray,
                          where: np.ndarray | None = None) -> np.ndarray:
    """Integrated tangential speed of each foot (4) while in stance [m], counting only the ticks where
    ``where`` (T×4 flags) holds when it is given."""
    held = _held_stance(stance)
    if where is not None:
        held &= np.asarray(where, dtype=bool)
    return np.sum(tangential_speeds(foot_vel, normals) * held, axis=0) * dt


def lightly_loaded(forces: np.ndarray, normals: np.ndarray, share: float = 0.1) -> np.ndarray:
    """Flags (T×4): the foot carries less than ``share`` of the summed normal force of all feet at that tick.

    On average a stance foot carries 25–33 % of the load; below 10 % it is being unloaded before its
    lift-off or loaded after its touch-down, or it is the third foot of a three-foot stance whose
    weight rests almost on the line through the other two.
    """
    fn = normal_components(forces, normals)
    return fn < share * np.sum(fn, axis=-1, keepdims=True)


LIFT_SHARE = (5.0 - 5.0 ** 0.5) / 10.0
"""Share of a swing in which the static walk's swing foot accelerates upwards: its height bump
``64 s³(1−s)³`` has a positive second derivative ``∝ s(1−s)(5s² − 5s + 1)`` for s < (5 − √5)/10."""


def early_swing(stance: np.ndarray, share: float = LIFT_SHARE) -> np.ndarray:
    """Flags (T): the tick lies in the first ``share`` of a run of ticks where some leg is out of stance.

    With the default share, the part of each swing where the swing foot accelerates upwards: its
    reaction pushes the torso down at that leg's hip, and for a hind leg moves the centre of pressure
    behind the CoM, away from the front foot diagonal to it. A run cut by the start or end of the
    record is measured as recorded.
    """
    swinging = ~np.all(np.asarray(stance, dtype=bool), axis=1)
    flags = np.zeros(len(swinging), dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], swinging.astype(np.int8), [0]))))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):  # runs [start, stop)
        flags[start:start + int(round(share * (stop - start)))] = True
    return flags


@njit(cache=True)
def _split_on_plane(x, normal):
    """(n·x, |x − (n·x) n|) of one 3-vector: its normal component and tangential magnitude."""
    xn = x[0] * normal[0] + x[1] * normal[1] + x[2] * normal[2]
    t2 = 0.0
    for c in range(3):
        d = x[c] - xn * normal[c]
        t2 += d * d
    return xn, np.sqrt(t2)


@njit(cache=True)
def policy_step_summary(costs, failed, taus, forces, stance, foot_vel, normals, torque_limit, mu):
    """Statistics of the control ticks of one policy step (the residual env's ``info``), in one pass.

    Args:
        costs (T) [N·m], failed (T) flags: QP trade-off costs and fallbacks; taus (T×12) [N·m];
        forces (T×4×3) [N] predicted contact forces; stance (T×4) flags; foot_vel (T×4×3) [m/s];
        normals (4×3) the ground normal under each foot; torque_limit [N·m]; mu the QP's pyramid coefficient.

    Returns ``(mean_cost, failures, torques_saturated, friction_active, slip_max, slip_sum)``: torques at
    ≥ 99.9 % of the limit, stance feet whose tangential force is ≥ 99 % of μ times the normal force (as
    :func:`normal_and_tangential` splits it), and the largest and summed tangential speed of stance feet
    (as :func:`tangential_speeds`) [m/s].
    """
    T = costs.shape[0]
    mean_cost = costs.sum() / T
    failures = 0
    saturated = 0
    friction_active = 0
    slip_max = 0.0
    slip_sum = 0.0
    for t in range(T):
        if failed[t]:
            failures += 1
        for j in range(taus.shape[1]):
            if abs(taus[t, j]) >= 0.999 * torque_limit:
                saturated += 1
        for i in range(stance.shape[1]):
            if not stance[t, i]:
                continue
            fn, ft = _split_on_plane(forces[t, i], normals[i])
            if ft >= 0.99 * mu * max(fn, 1e-9):
                friction_active += 1
            vt = _split_on_plane(foot_vel[t, i], normals[i])[1]
            slip_max = max(slip_max, vt)
            slip_sum += vt
    return mean_cost, failures, saturated, friction_active, slip_max, slip_sum


def walked(run: dict, share: float = 0.8) -> bool:
    """A walk's verdict from its metrics: no fall and at least ``share`` of the commanded distance."""
    return not run["fell"] and run["distance_m"] >= share * run["commanded_distance_m"]
