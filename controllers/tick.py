"""One control tick's algebra fused into a single compiled call (the controller's hot path).

This module adds no mathematics: it chains the kernels of :mod:`controllers.projection`
(eqs. 1–9, 35), :mod:`controllers.impedance` (15–18, 29), :mod:`controllers.underactuation` (24) and
:mod:`controllers.qp` (36–39) inside one numba function, so that a tick pays the Python call overhead
once instead of per operation. ``tests/test_tick.py`` checks it against the module-by-module path.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.impedance import _impedance_kernel
from controllers.linalg import cho_solve_nb, psd_pseudo_inverse_nb
from controllers.projection import _project_kernel
from controllers.qp import QPProblem, _qp_kernel
from controllers.underactuation import _actuation_kernel

FORM_CODES = {"hard": 0, "tradeoff": 1, "swing_nullspace": 2}


@njit(cache=True)
def fused_tick(M, h, foot_jac, foot_drift, foot_pos, foot_pos_jac, foot_pos_drift, v, base_jac, base_drift,
               stance, e, e_dot, acc_des, K, D, F0, foot_pos_ref, foot_vel_ref, foot_acc_ref, Ks, Ds, Cs, Ts,
               f_min, f_max, tau_limit, epsilon, w_t, form, rel_tol, fn_prev, fn_floor, load_weighted):
    """Projection, torso and swing impedance, underactuation and the QP data of one tick.

    ``f_min``, ``f_max`` and ``fn_prev`` are per leg (4); ``Cs``, ``Ts`` are the stance feet's rows. With
    ``load_weighted``, the tangential rows of stance foot i are scaled by √(f̄ / fn,i), fn,i =
    max(fn_prev,i, fn_floor) the previous tick's normal force and f̄ their mean (QPConfig.load_weighted_tangential).

    Returns ``(ok, H, g, C, l, u, lb, ub, A, y, tau_s, A_lam, b_lam, b_full)`` where ``b_full`` is the
    motion-space target Zᵀ τm of (25) (for the fallback) and ``ok`` is False for a degenerate stance.
    """
    n_st = 0
    for i in range(4):
        if stance[i]:
            n_st += 1
    k = 3 * n_st
    f_lo = np.empty(n_st)
    f_hi = np.empty(n_st)
    fn = np.empty(n_st)
    r = 0
    for i in range(4):
        if stance[i]:
            f_lo[r], f_hi[r], fn[r] = f_min[i], f_max[i], max(fn_prev[i], fn_floor)
            r += 1
    if load_weighted:
        Ts = Ts.copy()
        mean = fn.sum() / n_st
        for r in range(k):
            Ts[r] *= np.sqrt(mean / fn[r // 3])
    Jc = np.empty((k, 18))
    drift = np.empty(k)
    r = 0
    for i in range(4):
        if stance[i]:
            Jc[r:r + 3] = foot_jac[i]
            drift[r:r + 3] = foot_drift[i]
            r += 3
    ok, Q1, R, Z, L, Pdot_v, Ms_inv_Zt, McP, G, g0, A_lam, b_lam = _project_kernel(Jc, drift, M, h)
    A, A_pinv = _actuation_kernel(Z)
    _, _, _, Fb = _impedance_kernel(base_jac, base_drift, Z, Ms_inv_Zt, g0, e, e_dot, acc_des, K, D, F0, rel_tol)
    JbtF = base_jac.T @ Fb
    b_torso = Z.T @ JbtF
    JstF = np.zeros(18)
    n_sw = 4 - n_st
    Ys = np.empty((3 * n_sw, Z.shape[1]))
    zero3 = np.zeros(3)
    s = 0
    for i in range(4):
        if not stance[i]:
            J = np.ascontiguousarray(foot_pos_jac[i])
            Y, _, _, Fs = _impedance_kernel(J, foot_pos_drift[i], Z, Ms_inv_Zt, g0, foot_pos[i] - foot_pos_ref[i],
                                              J @ v - foot_vel_ref[i], foot_acc_ref[i], Ks, Ds, zero3, rel_tol)
            JstF += J.T @ Fs
            Ys[3 * s:3 * s + 3] = Y
            s += 1
    b_swing = Z.T @ JstF
    b_full = b_torso + b_swing
    tau_s = np.zeros(12)
    if form == 2 and n_sw > 0:
        # Zᵀ N_sᵀ τm,b = b_b − Ysᵀ Λs Ys Ms⁻¹ b_b  (N_sᵀ = P − P Jsᵀ Λs Js Mc⁻¹ P), eq. (38).
        Lam_s = psd_pseudo_inverse_nb(Ys @ cho_solve_nb(L, np.ascontiguousarray(Ys.T)), rel_tol)
        y = b_torso - Ys.T @ (Lam_s @ (Ys @ (Ms_inv_Zt @ JbtF)))
        tau_s = A_pinv @ b_swing  # (39), form (24)
    else:
        y = b_full
    H, g, C, l, u, lb, ub = _qp_kernel(A, A_pinv, y, A_lam, b_lam, Cs, Ts, f_lo, f_hi, tau_limit, epsilon, w_t,
                                       tau_s, form == 0)
    return ok, H, g, C, l, u, lb, ub, A, y, tau_s, A_lam, b_lam, b_full


@njit(cache=True)
def finish_tick(tau_a, tau_s, A, y, A_lam, b_lam, stance, normals):
    """τ = τa + τs,a (39), the trade-off cost ‖A τa − y‖ [N·m], the predicted contact forces
    λ = Aλ τ + bλ (35) per leg (4×3, zero rows for swing legs) [N] and their normal parts (4) [N]."""
    tau = tau_a + tau_s
    cost = np.sqrt(np.sum((A @ tau_a - y) ** 2))
    lam = A_lam @ tau + b_lam
    forces = np.zeros((4, 3))
    fn = np.zeros(4)
    r = 0
    for i in range(4):
        if stance[i]:
            for c in range(3):
                forces[i, c] = lam[r + c]
                fn[i] += lam[r + c] * normals[i, c]
            r += 3
    return tau, cost, forces, fn


@njit(cache=True)
def fused_tick_into(M, h, foot_jac, foot_drift, foot_pos, foot_pos_jac, foot_pos_drift, v, base_jac, base_drift,
                    stance, e, e_dot, acc_des, K, D, F0, foot_pos_ref, foot_vel_ref, foot_acc_ref, Ks, Ds, Cs, Ts,
                    f_min, f_max, tau_limit, epsilon, w_t, form, rel_tol, fn_prev, fn_floor, load_weighted,
                    H, g, C, l, u, lb, ub, A, y, tau_s, A_lam, b_lam, b_full):
    """:func:`fused_tick` written into the given arrays (sized for this stance's number of feet); returns ``ok``."""
    out = fused_tick(M, h, foot_jac, foot_drift, foot_pos, foot_pos_jac, foot_pos_drift, v, base_jac, base_drift,
                     stance, e, e_dot, acc_des, K, D, F0, foot_pos_ref, foot_vel_ref, foot_acc_ref, Ks, Ds, Cs, Ts,
                     f_min, f_max, tau_limit, epsilon, w_t, form, rel_tol, fn_prev, fn_floor, load_weighted)
    H[:] = out[1]
    g[:] = out[2]
    C[:] = out[3]
    l[:] = out[4]
    u[:] = out[5]
    lb[:] = out[6]
    ub[:] = out[7]
    A[:] = out[8]
    y[:] = out[9]
    tau_s[:] = out[10]
    A_lam[:] = out[11]
    b_lam[:] = out[12]
    b_full[:] = out[13]
    return out[0]


class TickWorkspace:
    """Preallocated outputs of :func:`fused_tick_into` for a stance of ``n_stance`` feet (reused every tick:
    boxing thirteen fresh arrays per tick costs ~10 µs). ``problem`` is the QP over these arrays."""

    NAMES = ("H", "g", "C", "l", "u", "lb", "ub", "A", "y", "tau_s", "A_lam", "b_lam", "b_full")

    def __init__(self, n_stance: int, hard: bool) -> None:
        k = 3 * n_stance
        m = 18 - k
        shapes = {"H": (12, 12), "g": (12,), "C": (5 * n_stance, 12), "l": (5 * n_stance,), "u": (5 * n_stance,),
                  "lb": (12,), "ub": (12,), "A": (m, 12), "y": (m,), "tau_s": (12,), "A_lam": (k, 12), "b_lam": (k,),
                  "b_full": (m,)}
        for name in self.NAMES:
            setattr(self, name, np.zeros(shapes[name]))
        self.arrays = tuple(getattr(self, name) for name in self.NAMES)
        self.problem = QPProblem(H=self.H, g=self.g, A=self.A if hard else None, b=self.y if hard else None, C=self.C,
                                 l=self.l, u=self.u, lb=self.lb, ub=self.ub)
