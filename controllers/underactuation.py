r"""The underactuation fix, eqs. (19)–(24): motion-space torques that the 12 motors can produce.

A generalised force :math:`J_x^T F` has non-zero base rows, which no motor produces (19). Adding a
constraint-space torque changes no motion (20) and can cancel them (22)–(23). The minimum-norm
actuated torque with the same motion-space component is (24):
:math:`\tau_a = (P S^T)^+ P J_x^T F`.

With the orthonormal motion-space basis Z (``P = Z Zᵀ``), :math:`(P S^T)^+ P = A^+ Z^T` where
:math:`A = Z^T S^T` ((18−k)×12, full row rank for a proper stance), so
:math:`\tau_a = A^T (A A^T)^{-1} Z^T J_x^T F`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.linalg import cho_solve_nb


def selection_matrix() -> np.ndarray:
    """S = [0_{12×6} I_12] (12×18): τ = Sᵀ τa."""
    return np.hstack([np.zeros((12, 6)), np.eye(12)])


def underactuation_consistent_torque(P: np.ndarray, tau_x: np.ndarray) -> np.ndarray:
    """Eq. (23): τ = (I − [(I − B)(I − P)]⁺) τx, with zero base rows and P τ = P τx (literal form)."""
    n = P.shape[0]
    B = np.diag(np.r_[np.zeros(6), np.ones(n - 6)])
    I = np.eye(n)
    return (I - np.linalg.pinv((I - B) @ (I - P))) @ tau_x


def motion_space_actuation(Z: np.ndarray) -> np.ndarray:
    """A = Zᵀ Sᵀ ((18−k)×12): the motion-space part of an actuated torque."""
    return Z[6:].T


@njit(cache=True)
def _actuation_kernel(Z):
    A = np.ascontiguousarray(Z[6:].T)
    L = np.linalg.cholesky(A @ A.T)
    pinv = np.ascontiguousarray(cho_solve_nb(L, A).T)  # A⁺ = Aᵀ (A Aᵀ)⁻¹
    return A, pinv


class MotionSpaceActuation:
    """A = Zᵀ Sᵀ with its pseudo-inverse A⁺ = Aᵀ (A Aᵀ)⁻¹, computed once per tick."""

    __slots__ = ("A", "pinv")

    def __init__(self, Z: np.ndarray) -> None:
        self.A, self.pinv = _actuation_kernel(np.ascontiguousarray(Z))

    def torque(self, generalized_force_z: np.ndarray) -> np.ndarray:
        """Eq. (24): τa = A⁺ b, the minimum-norm actuated torque with motion-space part ``b = Zᵀ τx``."""
        return self.pinv @ generalized_force_z


def minimum_norm_actuated_torque(Z: np.ndarray, generalized_force_z: np.ndarray) -> np.ndarray:
    """Eq. (24) in motion-space coordinates: τa = A⁺ b with ``b = Zᵀ τx`` [N·m]."""
    return MotionSpaceActuation(Z).torque(generalized_force_z)
