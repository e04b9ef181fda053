r"""Projected inverse dynamics, eqs. (1)–(9) and the contact-force map (35).

With the stacked stance-foot constraint Jacobian :math:`J_c` (k×18, full row rank) the paper's
projector is :math:`P = I - J_c^+ J_c` and the constraint inertia :math:`M_c = PM + I - P`.

This module computes every quantity through one QR factorisation :math:`J_c^T = [Q_1\ Z]\,[R; 0]`
and one Cholesky factorisation instead of explicit inverses (docs/equations.md §3 step 2, [R] "use
factorisations"):

* :math:`P = Z Z^T` (Z an orthonormal basis of the motion space :math:`\mathcal N(J_c)`),
* :math:`J_c^+ = Q_1 R^{-T}`, :math:`(J_c^T)^+ = R^{-1} Q_1^T`,
* :math:`M_c^{-1} P = Z M_s^{-1} Z^T` with the SPD :math:`M_s = Z^T M Z` (Cholesky), which equals the
  spec's :math:`(PMP + I - P)^{-1} P`,
* :math:`M_c^{-1} u = Z M_s^{-1} Z^T (u - M(I-P)u) + (I-P)u` (from :math:`(I-P)M_c = I-P` and
  :math:`P M_c = P M`).

The literal forms (:func:`projector`, :func:`constraint_inertia`) are kept for tests and reading.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.dynamics.linalg import cho_solve_nb, householder_qr, solve_lower_nb, solve_upper_nb


def projector(Jc: np.ndarray) -> np.ndarray:
    """P = I − Jc⁺ Jc, the orthogonal projector onto the null space of ``Jc`` (literal form)."""
    Jc_pinv = Jc.T @ np.linalg.inv(Jc @ Jc.T)
    return np.eye(Jc.shape[1]) - Jc_pinv @ Jc


def constraint_inertia(P: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Mc = P M + I − P, eq. (6) (literal form; invertible, not symmetric)."""
    return P @ M + np.eye(M.shape[0]) - P


@njit(cache=True)
def _project_kernel(Jc, Jc_drift, M, h):
    """All per-tick products of the projection, in compiled code (see the module docstring)."""
    k = Jc.shape[0]
    n = Jc.shape[1]
    Q, R = householder_qr(np.ascontiguousarray(Jc.T))
    ok = True
    dmax = 0.0
    dmin = np.inf
    for i in range(k):
        d = abs(R[i, i])
        dmax = max(dmax, d)
        dmin = min(dmin, d)
    if dmin < 1e-9 * max(1.0, dmax):
        ok = False
    Q1 = np.ascontiguousarray(Q[:, :k])
    Z = np.ascontiguousarray(Q[:, k:])
    Ms = Z.T @ M @ Z
    L = np.linalg.cholesky(0.5 * (Ms + Ms.T))
    # Ṗ v = −Jc⁺ (J̇c v) with Jc⁺ = Q1 R⁻ᵀ, eq. (5) [R].
    w = solve_lower_nb(np.ascontiguousarray(R.T), Jc_drift.reshape(k, 1))
    Pdot_v = -(Q1 @ w.reshape(k))
    Ms_inv_Zt = cho_solve_nb(L, np.ascontiguousarray(Z.T))
    Mc_inv_P = Z @ Ms_inv_Zt
    G = np.ascontiguousarray(Mc_inv_P[:, 6:])
    g0 = -(Mc_inv_P @ (h + M @ Pdot_v)) + Pdot_v
    # λ = (Jcᵀ)⁺ (M v̇ + h − Sᵀ τa), (Jcᵀ)⁺ = R⁻¹ Q1ᵀ, eq. (35).
    rhs = np.empty((n, 13))
    rhs[:, :12] = M @ G
    for i in range(12):
        rhs[6 + i, i] -= 1.0
    rhs[:, 12] = M @ g0 + h
    X = solve_upper_nb(R, Q1.T @ rhs)
    A_lam = np.ascontiguousarray(X[:, :12])
    b_lam = np.ascontiguousarray(X[:, 12])
    return ok, Q1, R, Z, L, Pdot_v, Ms_inv_Zt, Mc_inv_P, G, g0, A_lam, b_lam


class ProjectedDynamics:
    """The motion/constraint split of one tick for a given stance set.

    Attributes:
        Jc: stacked stance contact Jacobians (k×18).
        Jc_drift: stacked ``J̇c v`` (k) [m/s²].
        Q1: orthonormal basis of range(Jcᵀ), the constraint space (18×k).
        R: upper-triangular factor, ``Jcᵀ = Q1 R`` (k×k).
        Z: orthonormal basis of the motion space N(Jc) (18×(18−k)).
        Ms_chol: lower Cholesky factor L of ``Ms = Zᵀ M Z = L Lᵀ``.
        Ms_inv_Zt: ``Ms⁻¹ Zᵀ``; Mc_inv_P_matrix: ``Mc⁻¹ P = Z Ms⁻¹ Zᵀ``.
        Pdot_v: ``Ṗ v = −Jc⁺ J̇c v``, eq. (5) [R] (18).
        G, g0: ``v̇ = G τa + g0``, eq. (7).
        A_lam, b_lam: ``λ = Aλ τa + bλ``, eq. (35).
        M: inertia (18×18); h: nonlinear terms (18).
    """

    __slots__ = ("Jc", "Jc_drift", "Q1", "R", "Z", "Ms_chol", "Pdot_v", "Ms_inv_Zt", "Mc_inv_P_matrix", "G", "g0",
                 "A_lam", "b_lam", "M", "h")

    def __init__(self, Jc, Jc_drift, M, h) -> None:
        ok, Q1, R, Z, L, Pdot_v, Ms_inv_Zt, McP, G, g0, A_lam, b_lam = _project_kernel(Jc, Jc_drift, M, h)
        if not ok:
            raise ValueError(f"stance Jacobian is rank deficient (|diag R| = {np.abs(np.diagonal(R))}); check the stance set")
        self.Jc, self.Jc_drift, self.M, self.h = Jc, Jc_drift, M, h
        self.Q1, self.R, self.Z, self.Ms_chol, self.Pdot_v = Q1, R, Z, L, Pdot_v
        self.Ms_inv_Zt, self.Mc_inv_P_matrix, self.G, self.g0 = Ms_inv_Zt, McP, G, g0
        self.A_lam, self.b_lam = A_lam, b_lam

    @property
    def k(self) -> int:
        """Number of constraint rows (3 per stance foot)."""
        return self.Jc.shape[0]

    @property
    def P(self) -> np.ndarray:
        """The projector P = Z Zᵀ (18×18)."""
        return self.Z @ self.Z.T

    def Mc_inv_P(self) -> np.ndarray:
        """Mc⁻¹ P = Z Ms⁻¹ Zᵀ (18×18, symmetric positive semidefinite)."""
        return self.Mc_inv_P_matrix

    def Mc_inv(self, u: np.ndarray) -> np.ndarray:
        """Mc⁻¹ u without forming Mc: ``Z Ms⁻¹ Zᵀ (u − M (I−P) u) + (I−P) u``."""
        u_c = u - self.Z @ (self.Z.T @ u)
        return self.Mc_inv_P_matrix @ (u - self.M @ u_c) + u_c

    def acceleration_map(self) -> tuple[np.ndarray, np.ndarray]:
        """(G, g0) with ``v̇ = G τa + g0``, eq. (7): ``v̇ = Mc⁻¹ (P Sᵀ τa − P h + Ṗ v)``.

        Since Ṗv lies in the constraint space, ``Mc⁻¹ Ṗv = −Mc⁻¹P M Ṗv + Ṗv``, hence
        ``G = Mc⁻¹ P Sᵀ`` and ``g0 = −Mc⁻¹ P (h + M Ṗv) + Ṗv``.
        """
        return self.G, self.g0

    def contact_force_map(self) -> tuple[np.ndarray, np.ndarray]:
        """(Aλ, bλ) with ``λ = Aλ τa + bλ``, eq. (35): the ground reaction forces on the robot [N].

        ``λ = (Jcᵀ)⁺ (M v̇ + h − Sᵀ τa)`` with v̇ from (7); identical to (9) and to the KKT solution.
        """
        return self.A_lam, self.b_lam


def project(Jc: np.ndarray, Jc_drift: np.ndarray, M: np.ndarray, h: np.ndarray) -> ProjectedDynamics:
    """Factorise the stance constraint ``Jc`` (k×18) once for this tick.

    Raises:
        ValueError: if ``Jc`` is rank deficient (degenerate stance).
    """
    return ProjectedDynamics(np.ascontiguousarray(Jc, dtype=float), np.ascontiguousarray(Jc_drift, dtype=float),
                             M, h)
