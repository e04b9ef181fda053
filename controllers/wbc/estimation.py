r"""Disturbance / model-error estimation and compensation, eqs. (26)–(29).

The closed loop of (18) is :math:`\Lambda_c \ddot e + D_d \dot e + K_d e = F_x` (10), so the external
wrench on a task is estimated from its impedance error (26); the paper's experiments use only the
static part :math:`\hat F_x \approx K_d e` because ë and ė are noisy. With an unmodelled load the
estimate contains the model error too (28). Compensation (29) samples :math:`\hat F_0 = K_d e(t_{on})`
once and subtracts it from the torso force from then on.

Sign convention: e = x − xd. A 30 N downward push makes :math:`e_z < 0`, so
:math:`\hat F_{x,z} = K_{d,z} e_z \approx -30` N: the estimate is the external force itself.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.wbc.impedance import torso_errors


def disturbance_estimate(
    K: np.ndarray,
    e: np.ndarray,
    D: np.ndarray | None = None,
    e_dot: np.ndarray | None = None,
    Lam: np.ndarray | None = None,
    e_ddot: np.ndarray | None = None,
) -> np.ndarray:
    """Eq. (26): F̂x = Λc ë + Dd ė + Kd e, or the paper's F̂x ≈ Kd e when the rates are not given [N, N·m].

    K and D are the diagonal gains as vectors; Λc is a matrix.
    """
    F = K * e
    if D is not None and e_dot is not None:
        F = F + D * e_dot
    if Lam is not None and e_ddot is not None:
        F = F + Lam @ e_ddot
    return F


@njit(cache=True)
def torso_errors_and_estimate_into(base_pos, base_rot, base_twist, torso_pos, torso_rot, torso_vel, torso_angvel,
                                   torso_acc, torso_angacc, K, D, full_form, e, e_dot, acc, F):
    """The torso task's e, ė, ẍd (:func:`controllers.wbc.impedance.torso_errors`) into ``e``, ``e_dot``, ``acc`` and the
    estimate (26) into ``F`` [N, N·m]: F̂ = Kd e, or Kd e + Dd ė with ``full_form`` (ë is not measured). The same
    numbers as :func:`disturbance_estimate` (element-wise products and sums), in the same compiled call."""
    e[:], e_dot[:], acc[:] = torso_errors(base_pos, base_rot, base_twist, torso_pos, torso_rot, torso_vel, torso_angvel,
                                          torso_acc, torso_angacc)
    for i in range(6):
        F[i] = K[i] * e[i]
    if full_form:
        for i in range(6):
            F[i] = F[i] + D[i] * e_dot[i]


class Compensation:
    """Eq. (29): F̂0 sampled once at ``on_s`` and held; subtracted from the torso impedance force."""

    def __init__(self, on_s: float | None, bias_N: float = 0.0) -> None:
        self.on_s = on_s
        self.bias_N = float(bias_N)
        self.F0: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the sampled F̂0."""
        self.F0 = None

    def offset(self, t: float, estimate: np.ndarray) -> np.ndarray | None:
        """F̂0 to subtract at time ``t`` (None before switch-on); samples ``estimate`` the first time."""
        if self.on_s is None or t < self.on_s:
            return None
        if self.F0 is None:
            F0 = np.array(estimate, dtype=float)
            norm = np.linalg.norm(F0[:3])
            if self.bias_N and norm > 0:
                F0[:3] += self.bias_N * F0[:3] / norm
            self.F0 = F0
        return self.F0
