r"""Projected inverse dynamics, eqs. (1)–(9) and the contact-force map (35).

With the stacked stance-foot constraint Jacobian :math:`J_c` (k×18, full row rank) the paper's
projector is :math:`P = I - J_c^+ J_c` and the constraint inertia :math:`M_c = PM + I - P`.

This module computes every quantity through one QR factorisation :math:`J_c^T = [Q_1\ Z]\,[R; 0]`
instead of explicit inverses (paper-math §3 step 2, [R] "use factorisations"):

* :math:`P = Z Z^T` (Z an orthonormal basis of the motion space :math:`\mathcal N(J_c)`),
* :math:`J_c^+ = Q_1 R^{-T}`, :math:`(J_c^T)^+ = R^{-1} Q_1^T`,
* :math:`M_c^{-1} P = Z M_s^{-1} Z^T` with the SPD :math:`M_s = Z^T M Z` (Cholesky), which equals the
  spec's :math:`(PMP + I - P)^{-1} P`.

The literal forms (:func:`projector`, :func:`constraint_inertia`) are kept for tests and reading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def projector(Jc: np.ndarray) -> np.ndarray:
    """P = I − Jc⁺ Jc, the orthogonal projector onto the null space of ``Jc`` (literal form)."""
    Jc_pinv = Jc.T @ np.linalg.inv(Jc @ Jc.T)
    return np.eye(Jc.shape[1]) - Jc_pinv @ Jc


def constraint_inertia(P: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Mc = P M + I − P, eq. (6) (literal form; invertible, not symmetric)."""
    return P @ M + np.eye(M.shape[0]) - P


@dataclass(frozen=True)
class ProjectedDynamics:
    """The motion/constraint split of one tick for a given stance set.

    Attributes:
        Jc: stacked stance contact Jacobians (k×18).
        Jc_drift: stacked ``J̇c v`` (k) [m/s²].
        Q1: orthonormal basis of range(Jcᵀ), the constraint space (18×k).
        R: upper-triangular factor, ``Jcᵀ = Q1 R`` (k×k).
        Z: orthonormal basis of the motion space N(Jc) (18×(18−k)).
        Ms_chol: lower Cholesky factor of ``Ms = Zᵀ M Z``.
        Pdot_v: ``Ṗ v = −Jc⁺ J̇c v``, eq. (5) [R] (18).
        M: inertia (18×18); h: nonlinear terms (18).
    """

    Jc: np.ndarray
    Jc_drift: np.ndarray
    Q1: np.ndarray
    R: np.ndarray
    Z: np.ndarray
    Ms_chol: np.ndarray
    Pdot_v: np.ndarray
    M: np.ndarray
    h: np.ndarray

    @property
    def k(self) -> int:
        """Number of constraint rows (3 per stance foot)."""
        return self.Jc.shape[0]

    @property
    def P(self) -> np.ndarray:
        """The projector P = Z Zᵀ (18×18)."""
        return self.Z @ self.Z.T

    def Ms_solve(self, B: np.ndarray) -> np.ndarray:
        """Ms⁻¹ B by the Cholesky factor."""
        L = self.Ms_chol
        return np.linalg.solve(L.T, np.linalg.solve(L, B))

    def Mc_inv_P(self) -> np.ndarray:
        """Mc⁻¹ P = Z Ms⁻¹ Zᵀ (18×18, symmetric positive semidefinite)."""
        return self.Z @ self.Ms_solve(self.Z.T)

    def Mc_inv(self, u: np.ndarray) -> np.ndarray:
        """Mc⁻¹ u without forming Mc: ``Z Ms⁻¹ Zᵀ (u − M (I−P) u) + (I−P) u``."""
        u_c = u - self.Z @ (self.Z.T @ u)
        return self.Z @ self.Ms_solve(self.Z.T @ (u - self.M @ u_c)) + u_c

    def acceleration_map(self) -> tuple[np.ndarray, np.ndarray]:
        """(G, g0) with ``v̇ = G τa + g0``, eq. (7): ``v̇ = Mc⁻¹ (P Sᵀ τa − P h + Ṗ v)``.

        G (18×12) [1/(kg·m²)-like units], g0 (18) [m/s², rad/s²].
        """
        Z = self.Z
        G = Z @ self.Ms_solve(Z[6:].T)
        g0 = -Z @ self.Ms_solve(Z.T @ (self.h + self.M @ self.Pdot_v)) + self.Pdot_v
        return G, g0

    def contact_force_map(self) -> tuple[np.ndarray, np.ndarray]:
        """(Aλ, bλ) with ``λ = Aλ τa + bλ``, eq. (35): the ground reaction forces on the robot [N].

        ``λ = (Jcᵀ)⁺ (M v̇ + h − Sᵀ τa)`` with v̇ from (7); identical to (9) and to the KKT solution.
        """
        G, g0 = self.acceleration_map()
        MG = self.M @ G
        MG[6:] -= np.eye(12)
        A_lam = np.linalg.solve(self.R, self.Q1.T @ MG)
        b_lam = np.linalg.solve(self.R, self.Q1.T @ (self.M @ g0 + self.h))
        return A_lam, b_lam


def project(Jc: np.ndarray, Jc_drift: np.ndarray, M: np.ndarray, h: np.ndarray) -> ProjectedDynamics:
    """Factorise the stance constraint ``Jc`` (k×18) once for this tick.

    Raises:
        ValueError: if ``Jc`` is rank deficient (degenerate stance).
    """
    k, n = Jc.shape
    Q, Rfull = np.linalg.qr(Jc.T, mode="complete")
    R = Rfull[:k, :k]
    diag = np.abs(np.diag(R))
    if k and diag.min() < 1e-9 * max(1.0, diag.max()):
        raise ValueError(f"stance Jacobian is rank deficient (|diag R| = {diag}); check the stance set")
    Q1, Z = Q[:, :k], Q[:, k:]
    Ms = Z.T @ M @ Z
    L = np.linalg.cholesky(Ms)
    # Ṗ v = −Jc⁺ (J̇c v), Jc⁺ = Q1 R⁻ᵀ.
    Pdot_v = -Q1 @ np.linalg.solve(R.T, Jc_drift) if k else np.zeros(n)
    return ProjectedDynamics(Jc=Jc, Jc_drift=Jc_drift, Q1=Q1, R=R, Z=Z, Ms_chol=L, Pdot_v=Pdot_v, M=M, h=h)
