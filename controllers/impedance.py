r"""Cartesian impedance in the motion space, eqs. (10)–(18), for the torso (6-D) and swing feet (3-D).

For a task with Jacobian :math:`J_x` and drift :math:`\dot J_x v`, under the stance constraint:

* (15) :math:`\Lambda_c = (J_x M_c^{-1} P J_x^T)^{-1}`, SVD-safe (§2.3 remark),
* (16) :math:`h_c = \Lambda_c J_x M_c^{-1}(P h - \dot P v) - \Lambda_c \dot J_x v
  = -\Lambda_c (J_x g_0 + \dot J_x v)` with :math:`g_0` the zero-torque acceleration of (7),
* (18) :math:`F = \Lambda_c \ddot x_d + h_c - D_d \dot e - K_d e`, which gives the closed loop
  :math:`\Lambda_c \ddot e + D_d \dot e + K_d e = F_x` (10) with :math:`\Lambda_d = \Lambda_c`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from controllers.projection import ProjectedDynamics


def orientation_error(R: np.ndarray, R_des: np.ndarray) -> np.ndarray:
    """e_R = log(R R_desᵀ)^∨ [rad], expressed in world axes (the angular rows of the torso Jacobian)."""
    return pin.log3(R @ R_des.T)


def svd_safe_inverse(Phi: np.ndarray, rel_tol: float) -> np.ndarray:
    """Inverse of the symmetric PSD ``Phi`` with singular values below ``rel_tol·σ_max`` dropped."""
    w, V = np.linalg.eigh(Phi)
    cutoff = rel_tol * max(float(w[-1]), 0.0)
    inv = np.where(w > cutoff, 1.0 / np.where(w > cutoff, w, 1.0), 0.0)
    return (V * inv) @ V.T


@dataclass(frozen=True)
class ImpedanceTask:
    """One impedance task evaluated at one tick.

    Attributes:
        J: task Jacobian (m×18); Y: ``J Z`` (m×(18−k)), the task seen in the motion space.
        Lam: Λc (m×m) [kg, kg·m²]; hc: (16) (m) [N, N·m].
        e, e_dot: task error and its rate (x − xd convention).
        F: the impedance force (18) (m) [N, N·m].
    """

    J: np.ndarray
    Y: np.ndarray
    Lam: np.ndarray
    hc: np.ndarray
    e: np.ndarray
    e_dot: np.ndarray
    F: np.ndarray


def impedance_task(
    pd: ProjectedDynamics,
    g0: np.ndarray,
    J: np.ndarray,
    drift: np.ndarray,
    e: np.ndarray,
    e_dot: np.ndarray,
    acc_des: np.ndarray,
    K: np.ndarray,
    D: np.ndarray,
    rel_tol: float,
    F_offset: np.ndarray | None = None,
) -> ImpedanceTask:
    """Evaluate eqs. (15), (16), (18) (or (29) with ``F_offset`` = F̂0) for one task.

    Args:
        pd: this tick's projected dynamics.
        g0: zero-torque constrained acceleration of (7) (18).
        J, drift: task Jacobian (m×18) and ``J̇ v`` (m).
        e, e_dot: error x − xd and ė (m).
        acc_des: desired task acceleration ẍd (m).
        K, D: stiffness and damping (m×m).
        rel_tol: SVD cut-off relative to the largest singular value.
        F_offset: F̂0 subtracted from F (model-error compensation, eq. 29).
    """
    Y = J @ pd.Z
    Phi = Y @ pd.Ms_solve(Y.T)
    Lam = svd_safe_inverse(0.5 * (Phi + Phi.T), rel_tol)
    hc = -Lam @ (J @ g0 + drift)
    F = Lam @ acc_des + hc - D @ e_dot - K @ e
    if F_offset is not None:
        F = F - F_offset
    return ImpedanceTask(J=J, Y=Y, Lam=Lam, hc=hc, e=e, e_dot=e_dot, F=F)
