"""Metrics of a rollout, as pure functions of a :class:`~quad_env.driver.RolloutLog`."""

from __future__ import annotations

import numpy as np


def rmse(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """Root mean square along ``axis``."""
    x = np.asarray(x, dtype=float)
    return np.sqrt(np.mean(x * x, axis=axis)) if x.size else np.full(x.shape[1:], np.nan)


def normal_and_tangential(forces: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normal component and tangential magnitude of contact forces (…×3) on a plane of unit ``normal`` [N]."""
    fn = forces @ normal
    return fn, np.linalg.norm(forces - fn[..., None] * normal, axis=-1)


def friction_ratios(forces: np.ndarray, stance: np.ndarray, normal: np.ndarray, min_normal_N: float = 5.0) -> np.ndarray:
    """Tangential / normal force of every stance foot and tick with a normal force above ``min_normal_N``.

    Args:
        forces: measured contact forces (T×4×3) [N]; stance: (T×4) flags; normal: ground normal (3).
    """
    fn, ft = normal_and_tangential(forces, normal)
    mask = stance.astype(bool) & (fn > min_normal_N)
    return ft[mask] / fn[mask]


def max_friction_ratio_per_tick(forces: np.ndarray, stance: np.ndarray, normal: np.ndarray,
                                min_normal_N: float = 5.0) -> np.ndarray:
    """Largest tangential / normal force ratio over the loaded stance feet at each tick (T); 0 when none."""
    fn, ft = normal_and_tangential(forces, normal)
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


def tangential_speeds(foot_vel: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Speed of each contact point in the ground plane (T×4) [m/s].

    The normal component is left out on purpose: MuJoCo's soft contacts let a foot sink a few
    millimetres when its load grows, which is not slip.
    """
    vn = foot_vel @ normal
    return np.linalg.norm(foot_vel - vn[..., None] * normal, axis=-1)


def stance_slip_speeds(foot_vel: np.ndarray, stance: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Tangential speed of each foot at every tick where the gait says it is (and was) in stance [m/s]."""
    return tangential_speeds(foot_vel, normal)[_held_stance(stance)]


def stance_slip_distance(foot_vel: np.ndarray, stance: np.ndarray, dt: float, normal: np.ndarray) -> float:
    """Integrated tangential foot speed while in stance, summed over feet [m]."""
    return float(np.sum(tangential_speeds(foot_vel, normal)[_held_stance(stance)]) * dt)
