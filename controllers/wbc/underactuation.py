r"""The underactuation fix, eqs. (19)–(24): motion-space torques that the 12 motors can produce.

A generalised force :math:`J_x^T F` has non-zero base rows, which no motor produces (19). Adding a
constraint-space torque changes no motion (20) and can cancel them (22)–(23). The minimum-norm
actuated torque with the same motion-space component is (24):
:math:`\tau_a = (P S^T)^+ P J_x^T F`.

With the orthonormal motion-space basis Z (``P = Z Zᵀ``), :math:`(P S^T)^+ P = A^+ Z^T` where
:math:`A = Z^T S^T` ((18−k)×12), so :math:`\tau_a = A^+ Z^T J_x^T F`. A has full row rank for a proper
stance (rank Jcb = 6), and :math:`A^+ = A^T (A A^T)^{-1}`; with two stance feet (rank Jcb = 5: the
rotation about the line through the feet has no actuated component) A loses one rank and (24) is the
least-squares torque by the Moore–Penrose pseudo-inverse (the paper's remark on trotting).
"""

from __future__ import annotations

import numpy as np


def selection_matrix(n_joints: int = 12) -> np.ndarray:
    """S = [0_{n×6} I_n] (n×(n+6)): τ = Sᵀ τa."""
    return np.hstack([np.zeros((n_joints, 6)), np.eye(n_joints)])


def underactuation_consistent_torque(P: np.ndarray, tau_x: np.ndarray) -> np.ndarray:
    """Eq. (23): τ = (I − [(I − B)(I − P)]⁺) τx, with zero base rows and P τ = P τx (literal form)."""
    n = P.shape[0]
    B = np.diag(np.r_[np.zeros(6), np.ones(n - 6)])
    I = np.eye(n)
    return (I - np.linalg.pinv((I - B) @ (I - P))) @ tau_x


def motion_space_actuation(Z: np.ndarray) -> np.ndarray:
    """A = Zᵀ Sᵀ ((18−k)×12): the motion-space part of an actuated torque."""
    return Z[6:].T


def actuation_rank(A: np.ndarray, rel_tol: float = 1e-6) -> int:
    """Rank of A = Zᵀ Sᵀ (singular values above ``rel_tol``·σ_max): 18 − k for a proper stance, one less
    with two stance feet (rank Jcb = 5)."""
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > rel_tol * s[0]))


class MotionSpaceActuation:
    """A = Zᵀ Sᵀ with its Moore–Penrose pseudo-inverse A⁺ (SVD; Aᵀ (A Aᵀ)⁻¹ when A has full row rank),
    computed once per tick. Singular values below ``rel_tol``·σ_max are dropped, so that A⁺ stays bounded
    when A loses rank (two stance feet)."""

    __slots__ = ("A", "pinv")

    def __init__(self, Z: np.ndarray, rel_tol: float = 1e-6) -> None:
        self.A = np.ascontiguousarray(Z[6:].T)
        self.pinv = np.ascontiguousarray(np.linalg.pinv(self.A, rcond=rel_tol))

    def torque(self, generalized_force_z: np.ndarray) -> np.ndarray:
        """Eq. (24): τa = A⁺ b, the minimum-norm actuated torque with motion-space part ``b = Zᵀ τx``."""
        return self.pinv @ generalized_force_z


def minimum_norm_actuated_torque(Z: np.ndarray, generalized_force_z: np.ndarray) -> np.ndarray:
    """Eq. (24) in motion-space coordinates: τa = A⁺ b with ``b = Zᵀ τx`` [N·m]."""
    return MotionSpaceActuation(Z).torque(generalized_force_z)
