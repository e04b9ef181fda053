"""Small dense linear algebra with low call overhead (LAPACK through SciPy's thin wrappers).

A control tick is dozens of operations on 3×3 to 18×18 matrices, where NumPy's generic wrappers cost
more than the arithmetic (``np.linalg.solve`` ≈ 15 µs, ``np.cross`` ≈ 35 µs on the project machine,
against 2–3 µs for the LAPACK calls below). Everything here is exact dense algebra; nothing is
approximated.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

_dpotrf = lapack.dpotrf
_dpotrs = lapack.dpotrs
_dtrtrs = lapack.dtrtrs
_dgeqrf = lapack.dgeqrf
_dorgqr = lapack.dorgqr


class NotPositiveDefinite(np.linalg.LinAlgError):
    """Raised by :func:`cholesky` when the matrix is not (numerically) positive definite."""


def cholesky(A: np.ndarray) -> np.ndarray:
    """Upper Cholesky factor U with ``A = Uᵀ U`` (A symmetric positive definite)."""
    U, info = _dpotrf(A, lower=0, clean=1)
    if info != 0:
        raise NotPositiveDefinite(f"matrix is not positive definite (LAPACK dpotrf info={info})")
    return U


def cho_solve(U: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Solve ``A X = B`` given the upper Cholesky factor U of A."""
    X, info = _dpotrs(U, B, lower=0)
    if info != 0:  # pragma: no cover - only for malformed arguments
        raise np.linalg.LinAlgError(f"dpotrs failed with info={info}")
    return X


def solve_upper(R: np.ndarray, B: np.ndarray, transpose: bool = False) -> np.ndarray:
    """Solve ``R X = B`` (or ``Rᵀ X = B``) for upper-triangular R."""
    X, info = _dtrtrs(R, B, lower=0, trans=1 if transpose else 0)
    if info != 0:
        raise np.linalg.LinAlgError(f"triangular factor is singular (dtrtrs info={info})")
    return X


_TRIU = {k: np.triu(np.ones((k, k))) for k in range(1, 19)}


def qr_complete(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Complete QR of a tall matrix A (n×k, n ≥ k): Q (n×n) orthogonal and R (k×k) upper, A = Q[:, :k] R."""
    n, k = A.shape
    full = np.zeros((n, n), order="F")
    full[:, :k] = A
    qr, tau, _, info = _dgeqrf(full)
    if info != 0:  # pragma: no cover
        raise np.linalg.LinAlgError(f"dgeqrf failed with info={info}")
    R = qr[:k, :k] * _TRIU[k]
    tau[k:] = 0.0  # the zero columns contribute identity reflectors
    Q, _, info = _dorgqr(qr, tau, lwork=max(1, 32 * n), overwrite_a=1)
    if info != 0:  # pragma: no cover
        raise np.linalg.LinAlgError(f"dorgqr failed with info={info}")
    return Q, R


def spd_factor_or_none(Phi: np.ndarray, rel_tol: float) -> np.ndarray | None:
    """Cholesky factor of the symmetric PSD ``Phi`` when it is well conditioned, else None.

    "Well conditioned" means every pivot² exceeds ``rel_tol`` times the largest diagonal entry, which
    bounds the eigenvalues away from the SVD cut-off used by :func:`psd_pseudo_inverse`.
    """
    U, info = _dpotrf(Phi, lower=0, clean=1)
    if info != 0:
        return None
    d = np.diagonal(U)
    if d.min() ** 2 <= rel_tol * float(np.max(np.diagonal(Phi))):
        return None
    return U


def psd_pseudo_inverse(Phi: np.ndarray, rel_tol: float) -> np.ndarray:
    """Pseudo-inverse of the symmetric PSD ``Phi`` with eigenvalues below ``rel_tol·λ_max`` dropped."""
    w, V = np.linalg.eigh(0.5 * (Phi + Phi.T))
    cutoff = rel_tol * max(float(w[-1]), 0.0)
    keep = w > cutoff
    inv = np.zeros_like(w)
    inv[keep] = 1.0 / w[keep]
    return (V * inv) @ V.T


def skew_rows(a: np.ndarray) -> np.ndarray:
    """Stack of skew-symmetric matrices [a_i]× (n×3×3) with ``[a]× b = a × b``."""
    n = a.shape[0]
    S = np.zeros((n, 3, 3))
    S[:, 0, 1] = -a[:, 2]
    S[:, 0, 2] = a[:, 1]
    S[:, 1, 0] = a[:, 2]
    S[:, 1, 2] = -a[:, 0]
    S[:, 2, 0] = -a[:, 1]
    S[:, 2, 1] = a[:, 0]
    return S


# --- compiled kernels (numba) --------------------------------------------------------------------
# The per-tick algebra runs in compiled code: each NumPy call from Python costs a few microseconds,
# which for matrices this small is more than the arithmetic. These kernels are plain dense algebra.

from numba import njit  # noqa: E402


@njit(cache=True)
def householder_qr(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Complete QR of a tall matrix A (n×k) by Householder reflections: Q (n×n), R (k×k), A = Q[:, :k] R."""
    n, k = A.shape
    Rw = A.copy()
    Q = np.eye(n)
    v = np.empty(n)
    for j in range(k):
        normx = 0.0
        for i in range(j, n):
            normx += Rw[i, j] * Rw[i, j]
        normx = np.sqrt(normx)
        if normx == 0.0:
            continue
        alpha = -normx if Rw[j, j] >= 0.0 else normx
        vnorm = 0.0
        for i in range(j, n):
            v[i] = Rw[i, j]
        v[j] -= alpha
        for i in range(j, n):
            vnorm += v[i] * v[i]
        vnorm = np.sqrt(vnorm)
        if vnorm == 0.0:
            continue
        for i in range(j, n):
            v[i] /= vnorm
        for c in range(j, k):
            s = 0.0
            for i in range(j, n):
                s += v[i] * Rw[i, c]
            s *= 2.0
            for i in range(j, n):
                Rw[i, c] -= s * v[i]
        for r in range(n):
            s = 0.0
            for i in range(j, n):
                s += Q[r, i] * v[i]
            s *= 2.0
            for i in range(j, n):
                Q[r, i] -= s * v[i]
    R = np.zeros((k, k))
    for i in range(k):
        for c in range(i, k):
            R[i, c] = Rw[i, c]
    return Q, R


@njit(cache=True)
def solve_lower_nb(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Forward substitution L X = B (L lower triangular, B n×m)."""
    n, m = B.shape
    X = np.empty((n, m))
    for c in range(m):
        for i in range(n):
            s = B[i, c]
            for j in range(i):
                s -= L[i, j] * X[j, c]
            X[i, c] = s / L[i, i]
    return X


@njit(cache=True)
def solve_upper_nb(U: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Back substitution U X = B (U upper triangular, B n×m)."""
    n, m = B.shape
    X = np.empty((n, m))
    for c in range(m):
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for j in range(i + 1, n):
                s -= U[i, j] * X[j, c]
            X[i, c] = s / U[i, i]
    return X


@njit(cache=True)
def cho_solve_nb(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Solve (L Lᵀ) X = B given the lower Cholesky factor L (B n×m)."""
    return solve_upper_nb(np.ascontiguousarray(L.T), solve_lower_nb(L, B))


@njit(cache=True)
def psd_pseudo_inverse_nb(Phi: np.ndarray, rel_tol: float) -> np.ndarray:
    """SVD-safe inverse of a symmetric PSD matrix (eigenvalues below rel_tol·λ_max dropped)."""
    w, V = np.linalg.eigh(0.5 * (Phi + Phi.T))
    cutoff = rel_tol * max(w[-1], 0.0)
    inv = np.zeros_like(w)
    for i in range(w.shape[0]):
        if w[i] > cutoff:
            inv[i] = 1.0 / w[i]
    return (V * inv) @ V.T
