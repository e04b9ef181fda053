r"""The tick's algebra written equation by equation: the readable twin of :mod:`controllers.wbc.tick`.

The controller runs the compiled kernel (:func:`controllers.wbc.tick.fused_tick_into`); this module computes
the same outputs from the equation-shaped modules, one paper equation per step, and is what a reader
checks against ``docs/equations.md`` and what ``tests/test_tick.py`` holds the kernel to (1e-9). A change
of the maths lands in both, in one commit, with that test.

1. projection (1)–(9), (35): :func:`controllers.wbc.projection.project`;
2. torso impedance (15)–(18), (29): :func:`controllers.wbc.impedance.impedance_task`;
3. the swing legs as one stacked task ``Js = [Js,1; Js,2; …]`` (15)–(18);
4. the QP target: (25) for (36)/(37); for (38) ``N_sᵀ τm,b`` with the literal
   ``N_sᵀ = P − P Jsᵀ Λs Js Mc⁻¹ P`` and the swing torque ``τs,a = (P Sᵀ)⁺ P Jsᵀ Fs`` (24), (39);
5. with two stance feet (rank Jcb = 5) no torque produces the motion-space direction u of the rotation
   about the line through the feet (uᵀ A = 0): the targets give up their part along u where it keeps the swing
   feet's acceleration and costs the least acceleration in the kinetic-energy metric,
   ``b ← b − w (uᵀ w)⁻¹ uᵀ b`` with ``w = Ms u − Ysᵀ Λs Ys u`` (eq. 24a of ``docs/equations.md``);
6. the QP's rows and cost (30)–(32), (36)–(38): :func:`controllers.wbc.qp.build_qp`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from controllers.wbc.impedance import ImpedanceTask, impedance_task
from controllers.wbc.projection import ProjectedDynamics, project
from controllers.wbc.qp import build_qp
from controllers.wbc.tick import TickInputs
from controllers.wbc.underactuation import MotionSpaceActuation


class ReferenceTick(NamedTuple):
    """The kernel's outputs (as :class:`controllers.wbc.tick.TickWorkspace` names them) and the steps behind them.

    Attributes:
        H, g, C, l, u, lb, ub: the QP (``½xᵀHx + gᵀx``, ``l ≤ Cx ≤ u``, ``lb ≤ x ≤ ub``; x = τa).
        A: A = Zᵀ Sᵀ; y: the motion-space target of the QP's cost; tau_s: τs,a of (39) [N·m].
        A_lam, b_lam: λ = Aλ τa + bλ (35) of the stance feet [N].
        b_full: Zᵀ τm of (25), the fallback's target.
        pd: the projected dynamics; torso: the torso task; swing: the stacked swing task (None in full stance).
    """

    H: np.ndarray
    g: np.ndarray
    C: np.ndarray
    l: np.ndarray
    u: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    A: np.ndarray
    y: np.ndarray
    tau_s: np.ndarray
    A_lam: np.ndarray
    b_lam: np.ndarray
    b_full: np.ndarray
    pd: ProjectedDynamics
    torso: ImpedanceTask
    swing: ImpedanceTask | None


def swing_task_rows(x: TickInputs) -> tuple[list[int], np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The swing legs (indices), and their stacked Jacobian Js (3s×n), drift J̇s v, error e = x − xd [m],
    its rate ė = Js v − ẋd [m/s] and ẍd [m/s²]."""
    swing = [i for i, s in enumerate(x.stance) if not s]
    Js = np.vstack([x.foot_pos_jac[i] for i in swing]) if swing else np.zeros((0, x.M.shape[0]))
    drift = np.concatenate([x.foot_pos_drift[i] for i in swing]) if swing else np.zeros(0)
    e = np.concatenate([x.foot_pos[i] - x.foot_pos_ref[i] for i in swing]) if swing else np.zeros(0)
    e_dot = Js @ x.v - (np.concatenate([x.foot_vel_ref[i] for i in swing]) if swing else np.zeros(0))
    acc = np.concatenate([x.foot_acc_ref[i] for i in swing]) if swing else np.zeros(0)
    return swing, Js, drift, e, e_dot, acc


def load_weighted_tangential_rows(Ts: np.ndarray, fn_stance: np.ndarray, fn_floor: float) -> np.ndarray:
    """Each stance foot's tangential rows scaled by √(f̄ / fn,i), fn,i = max(previous fn,i, floor) [N], f̄ their
    mean (QPConfig.load_weighted_tangential): the regulariser then spreads friction in proportion to load."""
    fn = np.maximum(fn_stance, fn_floor)
    return Ts * np.repeat(np.sqrt(fn.mean() / fn), 3)[:, None]


def unactuated_directions(A: np.ndarray, rel_tol: float = 1e-6) -> np.ndarray:
    """Orthonormal basis U (m×r) of the left null space of A = Zᵀ Sᵀ (uᵀ A = 0, singular values at or below
    ``rel_tol``·σ_max): motion-space torques no motor produces; empty (m×0) for a proper stance."""
    Uf, sv, _ = np.linalg.svd(A)
    rank = int(np.sum(sv > rel_tol * sv[0]))
    return Uf[:, rank:]


def realizable_along_swing_nullspace(b: np.ndarray, U: np.ndarray, Ms: np.ndarray, Ys: np.ndarray,
                                     Lam_s: np.ndarray) -> np.ndarray:
    """Eq. (24a): ``b − W (Uᵀ W)⁺ Uᵀ b`` with ``W = Ms U − Ysᵀ Λs Ys U``: the motion-space torque ``b`` without its
    unactuated part, given up where it keeps the swing feet's acceleration (Ys Ms⁻¹ W = 0) and costs the least
    acceleration in the kinetic-energy metric."""
    if U.shape[1] == 0:
        return b
    W = Ms @ U - Ys.T @ Lam_s @ Ys @ U
    return b - W @ (np.linalg.pinv(U.T @ W) @ (U.T @ b))


def reference_tick(x: TickInputs) -> ReferenceTick:
    """One tick's projection, impedance, underactuation and QP data, equation by equation (see the module
    docstring). Raises ``ValueError`` for a degenerate stance (as :func:`controllers.wbc.projection.project`)."""
    n = x.M.shape[0]
    idx = [i for i, s in enumerate(x.stance) if s]
    pd = project(x.foot_jac[idx].reshape(-1, n), x.foot_drift[idx].reshape(-1), x.M, x.h)  # (1)-(9)
    G, g0 = pd.acceleration_map()  # (7)
    A_lam, b_lam = pd.contact_force_map()  # (35)
    act = MotionSpaceActuation(pd.Z)  # (24): A = Zᵀ Sᵀ and A⁺
    P = pd.P
    torso = impedance_task(pd, g0, x.base_jac, x.base_drift, x.e, x.e_dot, x.acc_des, x.K, x.D, x.rel_tol,
                           F_offset=x.F0)  # (15)-(18), (29)
    tau_m_b = P @ (x.base_jac.T @ torso.F)  # τm,b = P Jbᵀ Fb
    swing_legs, Js, drift_s, e_s, e_s_dot, acc_s = swing_task_rows(x)
    swing = None
    tau_m_s = np.zeros(n)
    if swing_legs:
        reps = len(swing_legs)
        swing = impedance_task(pd, g0, Js, drift_s, e_s, e_s_dot, acc_s, np.tile(x.Ks, reps), np.tile(x.Ds, reps),
                               x.rel_tol)  # (15)-(18) for the stacked swing task
        tau_m_s = P @ (Js.T @ swing.F)  # Σ ω_i P Js,iᵀ Fs,i
    b_full = pd.Z.T @ (tau_m_b + tau_m_s)  # Zᵀ τm, (25)
    tau_s = np.zeros(x.M.shape[0] - 6)
    Ns_T = P - P @ Js.T @ swing.Lam @ Js @ pd.Mc_inv_P() if swing is not None else P  # N_sᵀ of (38)
    U = unactuated_directions(act.A)  # empty unless rank Jcb < 6
    Ms = pd.Z.T @ x.M @ pd.Z
    Ys, Lam_s = (swing.Y, swing.Lam) if swing is not None else (np.zeros((0, pd.Z.shape[1])), np.zeros((0, 0)))
    if x.form == 2 and swing is not None:
        y = pd.Z.T @ (Ns_T @ tau_m_b)
        tau_s = act.pinv @ realizable_along_swing_nullspace(pd.Z.T @ tau_m_s, U, Ms, Ys, Lam_s)  # τs,a, (24), (39)
    else:
        y = b_full
    y = realizable_along_swing_nullspace(y, U, Ms, Ys, Lam_s)  # (24a)
    Ts = x.Ts
    if x.load_weighted:
        Ts = load_weighted_tangential_rows(Ts, np.asarray(x.fn_prev)[idx], x.fn_floor)
    p = build_qp(act.A, y, A_lam, b_lam, None, 0.0, np.asarray(x.f_min)[idx], np.asarray(x.f_max)[idx], x.tau_limit,
                 x.epsilon, x.w_t, hard=x.form == 0, tau_shift=tau_s, A_pinv=act.pinv, rows=(x.Cs, Ts))  # (30)-(38)
    return ReferenceTick(H=p.H, g=p.g, C=p.C, l=p.l, u=p.u, lb=p.lb, ub=p.ub, A=act.A, y=y, tau_s=tau_s, A_lam=A_lam,
                         b_lam=b_lam, b_full=b_full, pd=pd, torso=torso, swing=swing)
