r"""Cartesian impedance in the motion space, eqs. (10)–(18), for the torso (6-D) and swing feet (3-D).

For a task with Jacobian :math:`J_x` and drift :math:`\dot J_x v`, under the stance constraint:

* (15) :math:`\Lambda_c = (J_x M_c^{-1} P J_x^T)^{-1}`, SVD-safe (§2.3 remark),
* (16) :math:`h_c = \Lambda_c J_x M_c^{-1}(P h - \dot P v) - \Lambda_c \dot J_x v
  = -\Lambda_c (J_x g_0 + \dot J_x v)` with :math:`g_0` the zero-torque acceleration of (7),
* (18) :math:`F = \Lambda_c \ddot x_d + h_c - D_d \dot e - K_d e`, which gives the closed loop
  :math:`\Lambda_c \ddot e + D_d \dot e + K_d e = F_x` (10) with :math:`\Lambda_d = \Lambda_c`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.dynamics.linalg import psd_pseudo_inverse_nb
from controllers.dynamics.model import RobotModel
from controllers.dynamics.terms import compute_terms
from controllers.state import RobotState
from controllers.wbc.config import ControllerConfig
from controllers.wbc.projection import ProjectedDynamics, project


@njit(cache=True)
def log3_nb(R):
    """The rotation vector θ·a of the rotation matrix R (so(3) logarithm, as ``pin.log3``) [rad].

    θ = arccos((tr R − 1)/2); away from 0 and π, θ a = θ/(2 sin θ) (R − Rᵀ)^∨. Near 0 the factor is
    its series 1 + θ²/6; near π the axis comes from the symmetric part, (R + Rᵀ)/2 = cos θ I + (1 − cos θ) a aᵀ,
    with the sign of (R − Rᵀ)^∨.
    """
    c = min(max(0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0), -1.0), 1.0)
    theta = np.arccos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) * 0.5  # sin θ · a
    if theta < 1e-4:
        return (1.0 + theta * theta / 6.0) * w
    if theta < np.pi - 1e-3:
        return (theta / np.sin(theta)) * w
    B = np.empty((3, 3))
    for r in range(3):
        for k in range(3):
            B[r, k] = (0.5 * (R[r, k] + R[k, r]) - (c if r == k else 0.0)) / (1.0 - c)
    k = 0
    for i in range(1, 3):
        if B[i, i] > B[k, k]:
            k = i
    a = B[:, k] / np.sqrt(B[k, k])
    if a[0] * w[0] + a[1] * w[1] + a[2] * w[2] < 0.0:
        a = -a
    return theta * a


@njit(cache=True)
def orientation_error_nb(R, R_des):
    """e_R = log(R R_desᵀ)^∨ [rad] (compiled)."""
    return log3_nb(R @ R_des.T)


def orientation_error(R: np.ndarray, R_des: np.ndarray) -> np.ndarray:
    """e_R = log(R R_desᵀ)^∨ [rad], expressed in world axes (the angular rows of the torso Jacobian)."""
    return orientation_error_nb(np.ascontiguousarray(R, dtype=float), np.ascontiguousarray(R_des, dtype=float))


@njit(cache=True)
def torso_errors(base_pos, base_rot, base_twist, torso_pos, torso_rot, torso_vel, torso_angvel, torso_acc,
                 torso_angacc):
    """The torso task's e = x − xd (position [m], orientation log(R R_dᵀ) [rad]), ė [m/s, rad/s] and the
    desired acceleration ẍd [m/s², rad/s²], each 6-D with linear rows first (world axes)."""
    e = np.empty(6)
    e_dot = np.empty(6)
    acc = np.empty(6)
    eR = orientation_error_nb(base_rot, torso_rot)
    for i in range(3):
        e[i] = base_pos[i] - torso_pos[i]
        e[3 + i] = eR[i]
        e_dot[i] = base_twist[i] - torso_vel[i]
        e_dot[3 + i] = base_twist[3 + i] - torso_angvel[i]
        acc[i] = torso_acc[i]
        acc[3 + i] = torso_angacc[i]
    return e, e_dot, acc


def svd_safe_inverse(Phi: np.ndarray, rel_tol: float) -> np.ndarray:
    """Inverse of the symmetric PSD ``Phi`` with singular values below ``rel_tol·σ_max`` dropped."""
    return psd_pseudo_inverse_nb(np.ascontiguousarray(Phi, dtype=float), rel_tol)


@njit(cache=True)
def _impedance_kernel(J, drift, Z, Ms_inv_Zt, g0, e, e_dot, acc_des, K, D, F_offset, rel_tol):
    Y = J @ Z
    Phi = Y @ (Ms_inv_Zt @ np.ascontiguousarray(J.T))
    Lam = psd_pseudo_inverse_nb(Phi, rel_tol)
    F = Lam @ (acc_des - J @ g0 - drift) - D * e_dot - K * e - F_offset
    return Y, Phi, Lam, F


class ImpedanceTask:
    """One impedance task evaluated at one tick.

    Attributes:
        J: task Jacobian (m×18); Y: ``J Z`` (m×(18−k)), the task seen in the motion space.
        Phi: ``Λc⁻¹ = J Mc⁻¹ P Jᵀ`` (m×m); Lam: Λc (15), SVD-safe.
        e, e_dot: task error and its rate (x − xd convention).
        F: the impedance force (18) (m) [N, N·m].
    """

    __slots__ = ("J", "Y", "Phi", "Lam", "e", "e_dot", "F")

    def __init__(self, J, Y, Phi, Lam, e, e_dot, F) -> None:
        self.J, self.Y, self.Phi, self.Lam, self.e, self.e_dot, self.F = J, Y, Phi, Lam, e, e_dot, F

    @property
    def singular(self) -> bool:
        """Whether Λc⁻¹ lost rank (the SVD-safe inverse dropped a direction)."""
        return bool(np.linalg.matrix_rank(self.Lam) < self.Lam.shape[0])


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

    ``F = Λc ẍd + hc − D ė − K e`` with ``hc = −Λc (J g0 + J̇ v)`` is computed as
    ``F = Λc (ẍd − J g0 − J̇ v) − D ė − K e``, with ``Λc = (J Mc⁻¹P Jᵀ)⁻¹`` always by the SVD-safe
    (eigen-decomposition) inverse of the §2.3 remark: exact when well conditioned, truncated near a
    singularity.

    Args:
        pd: this tick's projected dynamics.
        g0: zero-torque constrained acceleration of (7) (18).
        J, drift: task Jacobian (m×18) and ``J̇ v`` (m).
        e, e_dot: error x − xd and ė (m).
        acc_des: desired task acceleration ẍd (m).
        K, D: stiffness and damping, diagonal, as vectors (m) [N/m, N·s/m or rotational units].
        rel_tol: SVD cut-off relative to the largest singular value.
        F_offset: F̂0 subtracted from F (model-error compensation, eq. 29).
    """
    J = np.ascontiguousarray(J)
    offset = np.zeros(J.shape[0]) if F_offset is None else np.asarray(F_offset, dtype=float)
    Y, Phi, Lam, F = _impedance_kernel(J, np.asarray(drift, dtype=float), pd.Z, pd.Ms_inv_Zt, g0,
                                       np.asarray(e, dtype=float), np.asarray(e_dot, dtype=float),
                                       np.asarray(acc_des, dtype=float), np.asarray(K, dtype=float),
                                       np.asarray(D, dtype=float), offset, float(rel_tol))
    return ImpedanceTask(J, Y, Phi, Lam, e, e_dot, F)


def torso_motion_space_inertia(robot: RobotModel, q: np.ndarray, normals: np.ndarray, stance=(True, True, True, True),
                               rel_tol: float = ControllerConfig.svd_rel_tol) -> np.ndarray:
    """Eq. (15) for the torso at configuration ``q``: ``Λc = (Jb Mc⁻¹ P Jbᵀ)⁻¹`` (6×6) [kg, kg·m, kg·m²],
    by the controller's SVD-safe inverse (:func:`svd_safe_inverse`, cut-off ``rel_tol``).

    Λc depends on the configuration only (M, Jc, Jb), so the velocity is taken as zero. It converts an
    acceleration-level task error into the wrench that causes it: the HQP's gain·error (an
    acceleration) times Λc is its estimate of an external wrench, the "configuration-dependent
    conversion" of the paper's Section 5.2.

    Args:
        robot: the Pinocchio model (:class:`controllers.dynamics.model.RobotModel`); q: 19-vector (Pinocchio
        convention); normals: terrain normal per foot (4×3); stance: which feet are constrained.
    """
    terms = compute_terms(robot, RobotState(q=np.asarray(q, dtype=float), v=np.zeros(robot.model.nv)), np.asarray(normals, dtype=float))
    idx = [i for i, s in enumerate(stance) if s]
    pd = project(terms.foot_jac[idx].reshape(-1, 18), terms.foot_drift[idx].reshape(-1), terms.M, terms.h)
    return svd_safe_inverse(terms.base_jac @ pd.Mc_inv_P() @ terms.base_jac.T, rel_tol)
