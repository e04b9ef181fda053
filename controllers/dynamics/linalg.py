"""Small dense linear algebra, compiled with numba, for the controllers' per-tick kernels.

A control tick is dozens of operations on 3×3 to 18×18 matrices, where NumPy's generic wrappers cost
more than the arithmetic (``np.linalg.solve`` ≈ 15 µs, ``np.cross`` ≈ 35 µs on the project machine).
Everything here is exact dense algebra; nothing is approximated.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def householder_qr(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Complete QR of a tall matrix A (n×k) by Householder reflections: Q (n×n), R (k×k), A = Q[:, :k] R.

    Each reflection H = I − 2 v vᵀ is applied as ``X ← X − 2 v (vᵀ X)`` row by row, to the remaining
    columns of A and to Qᵀ (accumulated from I), so that every inner loop runs along a contiguous row.
    """
    n, k = A.shape
    Rw = A.copy()
    QT = np.eye(n)
    v = np.empty(n)
    s = np.empty(max(n, k))
    for j in range(k):
        normx = 0.0
        for i in range(j, n):
            normx += Rw[i, j] * Rw[i, j]
        normx = np.sqrt(normx)
        if normx == 0.0:
            continue
        alpha = -normx if Rw[j, j] >= 0.0 else normx
        for i in range(j, n):
            v[i] = Rw[i, j]
        v[j] -= alpha
        vnorm = 0.0
        for i in range(j, n):
            vnorm += v[i] * v[i]
        vnorm = np.sqrt(vnorm)
        if vnorm == 0.0:
            continue
        for i in range(j, n):
            v[i] /= vnorm
        for c in range(j, k):
            s[c] = 0.0
        for i in range(j, n):
            vi = v[i]
            for c in range(j, k):
                s[c] += vi * Rw[i, c]
        for i in range(j, n):
            vi2 = 2.0 * v[i]
            for c in range(j, k):
                Rw[i, c] -= vi2 * s[c]
        for c in range(n):
            s[c] = 0.0
        for i in range(j, n):
            vi = v[i]
            for c in range(n):
                s[c] += vi * QT[i, c]
        for i in range(j, n):
            vi2 = 2.0 * v[i]
            for c in range(n):
                QT[i, c] -= vi2 * s[c]
    R = np.zeros((k, k))
    for i in range(k):
        for c in range(i, k):
            R[i, c] = Rw[i, c]
    return np.ascontiguousarray(QT.T), R


@njit(cache=True)
def solve_lower_inplace(L: np.ndarray, X: np.ndarray) -> None:
    """Forward substitution X ← L⁻¹ X (L lower triangular n×n, X n×m). Row-oriented: every inner loop
    runs over the m right-hand sides; L may be a transposed view (then it solves Uᵀ X = B)."""
    n, m = X.shape
    for i in range(n):
        for j in range(i):
            lij = L[i, j]
            for c in range(m):
                X[i, c] -= lij * X[j, c]
        d = L[i, i]
        for c in range(m):
            X[i, c] /= d


@njit(cache=True)
def solve_upper_inplace(U: np.ndarray, X: np.ndarray) -> None:
    """Back substitution X ← U⁻¹ X (U upper triangular n×n, X n×m); U may be a transposed view
    (then it solves Lᵀ X = B)."""
    n, m = X.shape
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, n):
            uij = U[i, j]
            for c in range(m):
                X[i, c] -= uij * X[j, c]
        d = U[i, i]
        for c in range(m):
            X[i, c] /= d


@njit(cache=True)
def solve_lower_nb(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Forward substitution L X = B (L lower triangular, B n×m), into a new array."""
    X = B.copy()
    solve_lower_inplace(L, X)
    return X


@njit(cache=True)
def solve_upper_nb(U: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Back substitution U X = B (U upper triangular, B n×m), into a new array."""
    X = B.copy()
    solve_upper_inplace(U, X)
    return X


@njit(cache=True)
def cho_solve_nb(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Solve (L Lᵀ) X = B given the lower Cholesky factor L (B n×m), into a new array."""
    X = B.copy()
    cho_solve_inplace(L, X)
    return X


@njit(cache=True)
def cholesky_nb(A: np.ndarray, rel_pivot: float) -> tuple[bool, np.ndarray]:
    """Lower Cholesky factor L of the symmetric A (read from its lower triangle), A = L Lᵀ, in loops (no
    LAPACK call: ~0.2 µs for 6×6). ``ok`` is False, with L unfinished, when a pivot is not above
    ``rel_pivot``·|A_jj| and 0 (A not positive definite, or NaN)."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > rel_pivot * abs(A[j, j]) or not s > 0.0:
            return False, L
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    return True, L


@njit(cache=True)
def _spd_inverse_if_well_conditioned(Phi: np.ndarray, rel_tol: float) -> tuple[bool, np.ndarray]:
    """Φ⁻¹ by Cholesky, and whether it certifies λ_min(Φ) ≥ rel_tol·λ_max(Φ) (so no eigenvalue is
    below the pseudo-inverse's cut-off and Φ⁺ = Φ⁻¹). The test is sufficient, from the Frobenius
    norms: λ_max ≤ ‖Φ‖_F and λ_min = 1/‖Φ⁻¹‖₂ ≥ 1/‖Φ⁻¹‖_F."""
    n = Phi.shape[0]
    ok, L = cholesky_nb(0.5 * (Phi + Phi.T), 0.0)
    if not ok:
        return False, L
    X = cho_solve_nb(L, np.eye(n))
    inv = 0.5 * (X + X.T)
    norm_phi = 0.0
    norm_inv = 0.0
    for i in range(n):
        for j in range(n):
            norm_phi += Phi[i, j] * Phi[i, j]
            norm_inv += inv[i, j] * inv[i, j]
    return 1.0 / np.sqrt(norm_inv) >= rel_tol * np.sqrt(norm_phi), inv


@njit(cache=True)
def psd_pseudo_inverse_nb(Phi: np.ndarray, rel_tol: float) -> np.ndarray:
    """SVD-safe inverse of a symmetric PSD matrix (eigenvalues below rel_tol·λ_max dropped).

    When Cholesky certifies that no eigenvalue is that small (nearly always: Λc⁻¹ of a proper task),
    this is the plain inverse, ~1 µs; otherwise the eigendecomposition (3.5 µs for 3×3, 8 µs for 6×6).
    """
    ok, inv = _spd_inverse_if_well_conditioned(Phi, rel_tol)
    if ok:
        return inv
    w, V = np.linalg.eigh(0.5 * (Phi + Phi.T))
    cutoff = rel_tol * max(w[-1], 0.0)
    inv = np.zeros_like(w)
    for i in range(w.shape[0]):
        if w[i] > cutoff:
            inv[i] = 1.0 / w[i]
    return (V * inv) @ V.T


# --- In-place products for the fused tick (loops: no BLAS call, no allocation) ---------------------
# On 3×3 … 18×18 operands these beat a BLAS call, whose entry and dispatch cost more than the arithmetic,
# and keep the tick's compiled code small (it shares the core's caches with MuJoCo and Python).


@njit(cache=True)
def mm_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """out = A B (A n×p, B p×m, out n×m); on transposed views it gives Aᵀ B or A Bᵀ."""
    n, p = A.shape
    m = B.shape[1]
    for i in range(n):
        for j in range(m):
            out[i, j] = 0.0
        for k in range(p):
            a = A[i, k]
            for j in range(m):
                out[i, j] += a * B[k, j]


@njit(cache=True)
def mv_into(A: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = A x (A n×p)."""
    n, p = A.shape
    for i in range(n):
        s = 0.0
        for k in range(p):
            s += A[i, k] * x[k]
        out[i] = s


@njit(cache=True)
def mtv_into(A: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = Aᵀ x (A p×n)."""
    p, n = A.shape
    for i in range(n):
        out[i] = 0.0
    for k in range(p):
        a = x[k]
        for i in range(n):
            out[i] += A[k, i] * a


@njit(cache=True)
def cho_solve_inplace(L: np.ndarray, X: np.ndarray) -> None:
    """X ← (L Lᵀ)⁻¹ X given the lower Cholesky factor L (X n×m): L⁻¹, then L⁻ᵀ."""
    solve_lower_inplace(L, X)
    solve_upper_inplace(L.T, X)
