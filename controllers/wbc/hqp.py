r"""The hierarchical-QP (HQP) baseline of the paper's Section 5.1 (docs/equations.md §4).

De Lasa et al. (2010) strict priorities with the Herzog et al. (2016) dimension reduction: the torques
are eliminated through the equations of motion, the decision variables are
:math:`y = [\ddot q;\ \lambda] \in \mathbb R^{18+k}` (30 in four stance, 27 with one swing leg), and

.. math:: \tau_a(y) = M_a \ddot q + h_a - J_{c,a}^T \lambda

(the actuated rows of (1)). Levels, each a proxsuite QP over the null space of the ones above:

====  ==========================  ==========================================================
QP1   dynamic feasibility         ``M_u q̈ + h_u − J_c,uᵀ λ = 0`` (6 floating-base rows) and
                                  ``J_c q̈ = −J̇_c v`` as equalities; friction pyramids,
                                  unilateral bounds and torque limits as inequalities
QP2   torso                       ``J_b q̈ = ẍ_d − K e − D ė − J̇_b v`` (6 rows)
QP3   swing feet (if legs swing)  ``J_s q̈ = ẍ_s,d − K_s e_s − D_s ė_s − J̇_s v`` (3 rows each)
last  torque minimisation         ``‖τ_a(y)‖² + w_λ ‖λ‖² + w_t ‖Tλ‖²``
====  ==========================  ==========================================================

Three QPs in four stance, four with swing legs; ``HQPConfig.swing_above_torso`` swaps QP2 and QP3 (the trot). Level i solves
``min ‖A_i Z_{i−1} u − (b_i − A_i y*_{i−1})‖² + ε‖u‖²`` subject to every inequality, evaluated at
``y*_{i−1} + Z_{i−1} u`` (the inequalities all belong to QP1, as in De Lasa), then
``Z_i = Z_{i−1} (I − (A_i Z_{i−1})⁺ (A_i Z_{i−1}))`` with the pseudo-inverse by SVD (no Escande
variable reduction, docs/equations.md §4). The gains are acceleration-level, so the HQP's "disturbance
estimate" ``K e`` is an acceleration (m/s²), not a force (the paper's point).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from controllers.dynamics.model import RobotModel, load_robot_model
from controllers.dynamics.terms import empty_terms, terms_filler
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.wbc.impedance import torso_errors
from controllers.wbc.pc import ControlOutput
from controllers.wbc.qp import INF, QPProblem, TorqueQPSolver, stance_rows

log = logging.getLogger(__name__)


def _vec3(x) -> tuple[float, float, float]:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"HQP gains must be 3 finite numbers >= 0, got {x!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class HQPConfig:
    """HQP gains (acceleration level) and solver settings.

    The torso gains are tuned so that the HQP's effective vertical stiffness under the 30 N push
    matches the proposed controller's (1000 N/m, 30 mm drop): with an effective mass of ~26 kg,
    38 s⁻² gives the same drop (measured), critically damped (12 s⁻¹). docs/equations.md §6's 45 s⁻² [R]
    gives 25 mm. The swing gains (1000 s⁻², 63 s⁻¹, critically damped) replace §6's 600 / 35, with which
    the landing feet slipped up to 0.17 m/s on a μ = 0.5 floor (measured; 0.06 m/s with these).

    Attributes:
        K_lin_per_s2, D_lin_per_s: torso position stiffness [1/s²] and damping [1/s].
        K_ang_per_s2, D_ang_per_s: torso orientation stiffness [1/s²] and damping [1/s].
        K_swing_per_s2, D_swing_per_s: swing-foot stiffness [1/s²] and damping [1/s].
        mu: friction coefficient; pyramid: ``"inner"`` (μ/√2, as the proposed controller) or ``"outer"``.
        friction_margin: the HQP's pyramid uses ``friction_margin · μ`` [ours]. Strict priorities drive
            the friction rows to their bound whenever a higher task needs it: in the one-swing phases of
            the static walk the torso and swing tasks leave a diagonal stance foot at its 10 N minimum,
            and the last level keeps it there only with internal forces at the pyramid's corner, where
            a small error of the predicted force on that lightly loaded foot lets it slide (0.058 m/s
            on a μ = 0.5 floor with margin 1, 0.027 with 0.9, measured; more no-slip iterations change
            nothing). The proposed controller trades tracking instead and needs no margin.
        torque_limit_Nm: |τ| bound [N·m].
        epsilon: Tikhonov weight of the task levels.
        epsilon_last: Tikhonov weight of the last (torque) level; it acts only in the null space of
            every task, so it biases no task, and it keeps that nearly rank-0 level well conditioned
            (with 1e-6 proxsuite stalled at its iteration limit there, measured).
        force_weight: weight w_λ of ‖λ‖² in the last level [R].
        tangential_weight: weight w_t of the squared tangential contact forces in the last level [ours],
            relative to ‖τa‖²: the same ratio to the torque term as the proposed controller's (1e-3 / 1e-4);
            without it minimum torque puts the forces on the pyramid's corners and stance feet slip on
            a μ = 0.5 floor (measured: 0.19 m/s).
        max_iter, eps_abs: solver settings.
        inequality_slack: widening of the inequality bounds in the levels below QP1 [N, N·m], on top
            of the frozen violation of the level above (see ``_level_qp``).
        swing_above_torso: put the swing-foot level above the torso's (QP2 swing, QP3 torso) [ours; the
            trot's choice]. With two stance feet the body's rotation about the line through them has no
            contact force to act with; at strict priority the torso level takes it from the swing legs'
            accelerations, so the swing feet struck the floor mid-swing and a 0.5 m/s trot fell after 1.9 s
            (measured). With the swing feet first the torso keeps what the swing legs leave it (the P.C.'s
            (24a) gives that part up in its kinetic-energy metric instead).
    """

    K_lin_per_s2: tuple[float, float, float] = (38.0, 38.0, 38.0)
    D_lin_per_s: tuple[float, float, float] = (12.0, 12.0, 12.0)
    K_ang_per_s2: tuple[float, float, float] = (200.0, 200.0, 200.0)
    D_ang_per_s: tuple[float, float, float] = (28.0, 28.0, 28.0)
    K_swing_per_s2: tuple[float, float, float] = (1000.0, 1000.0, 1000.0)
    D_swing_per_s: tuple[float, float, float] = (63.0, 63.0, 63.0)
    mu: float = 0.5
    pyramid: str = "inner"
    friction_margin: float = 0.9
    torque_limit_Nm: float = 40.0
    epsilon: float = 1e-6
    epsilon_last: float = 1e-3
    force_weight: float = 1e-3
    tangential_weight: float = 10.0
    max_iter: int = 200
    eps_abs: float = 1e-7
    inequality_slack: float = 1e-6
    swing_above_torso: bool = False

    def __post_init__(self) -> None:
        for name in ("K_lin_per_s2", "D_lin_per_s", "K_ang_per_s2", "D_ang_per_s", "K_swing_per_s2", "D_swing_per_s"):
            object.__setattr__(self, name, _vec3(getattr(self, name)))
        if not (np.isfinite(self.mu) and self.mu > 0):
            raise ValueError(f"mu must be a finite number > 0, got {self.mu}")
        if not 0 < self.friction_margin <= 1:
            raise ValueError(f"friction_margin must be in (0, 1], got {self.friction_margin}")
        if self.pyramid not in ("inner", "outer"):
            raise ValueError(f"pyramid must be 'inner' or 'outer', got {self.pyramid!r}")

    @property
    def pyramid_mu(self) -> float:
        mu = self.friction_margin * self.mu
        return mu if self.pyramid == "outer" else mu / np.sqrt(2.0)


@njit(cache=True)
def _feasibility_rows(M, h, Jc, drift, Cs, f_min, f_max, tau_limit):
    """QP1 data: equalities A1 y = b1 (EoM base rows, contact), inequalities l ≤ C y ≤ u."""
    k = Jc.shape[0]
    n = 18 + k
    A1 = np.zeros((6 + k, n))
    A1[:6, :18] = M[:6]
    A1[:6, 18:] = -Jc[:, :6].T
    A1[6:, :18] = Jc
    b1 = np.empty(6 + k)
    b1[:6] = -h[:6]
    b1[6:] = -drift
    m = Cs.shape[0]
    C = np.zeros((m + 12, n))
    C[:m, 18:] = Cs
    l = np.zeros(m + 12)
    u = np.full(m + 12, INF)
    for i in range(m // 5):
        l[5 * i + 4] = f_min[i]
        u[5 * i + 4] = f_max[i]
    # τa(y) = Ma q̈ + ha − Jc,aᵀ λ within ±τ_limit.
    C[m:, :18] = M[6:]
    C[m:, 18:] = -Jc[:, 6:].T
    l[m:] = -tau_limit - h[6:]
    u[m:] = tau_limit - h[6:]
    return A1, b1, C, l, u


@njit(cache=True)
def _task_rows(foot_pos_jac, foot_pos, foot_pos_drift, base_jac, base_drift, base_pos, base_rot, base_twist, M, h, Jc, Ts,
               v, swing, torso_pos, torso_rot, torso_vel, torso_angvel, torso_acc, torso_angacc, foot_pos_ref,
               foot_vel_ref, foot_acc_ref, K, D, Ks, Ds, force_weight, tangential_weight):
    """The task levels' rows (compiled, as the proposed controller's kernel): the torso's (QP2)
    ``Jb q̈ = ẍd − K e − D ė − J̇b v``, the swing feet's (QP3) ``Js q̈ = ẍs,d − Ks es − Ds ės − J̇s v`` for the legs in
    ``swing``, and the last level's least-squares rows ``[Ma, −Jc,aᵀ; 0, √w_λ I; 0, √w_t T] y ≈ [−ha; 0; 0]``.
    Returns (A_torso, b_torso, A_swing, b_swing, A_torque, b_torque, e, ė)."""
    k = Jc.shape[0]
    n = 18 + k
    e, e_dot, acc = torso_errors(base_pos, base_rot, base_twist, torso_pos, torso_rot, torso_vel, torso_angvel,
                                 torso_acc, torso_angacc)
    A_torso = np.zeros((6, n))
    A_torso[:, :18] = base_jac
    b_torso = acc - K * e - D * e_dot - base_drift
    ns = swing.shape[0]
    A_sw = np.zeros((3 * ns, n))
    b_sw = np.empty(3 * ns)
    for j in range(ns):
        i = swing[j]
        J = np.ascontiguousarray(foot_pos_jac[i])
        A_sw[3 * j:3 * j + 3, :18] = J
        b_sw[3 * j:3 * j + 3] = (foot_acc_ref[i] - Ks * (foot_pos[i] - foot_pos_ref[i]) - Ds * (J @ v - foot_vel_ref[i])
                                 - foot_pos_drift[i])
    A_tau = np.zeros((12 + 2 * k, n))
    A_tau[:12, :18] = M[6:]
    A_tau[:12, 18:] = -np.ascontiguousarray(Jc[:, 6:].T)
    A_tau[12:12 + k, 18:] = np.sqrt(force_weight) * np.eye(k)
    A_tau[12 + k:, 18:] = np.sqrt(tangential_weight) * Ts
    b_tau = np.zeros(12 + 2 * k)
    b_tau[:12] = -h[6:]
    return A_torso, b_torso, A_sw, b_sw, A_tau, b_tau, e, e_dot


@njit(cache=True)
def _level_qp(A, b, Z, y, C, l, u, eps, slack):
    """Level QP in u (y = y* + Z u): H, g and the shifted inequalities.

    Higher-level slacks are frozen (docs/equations.md §4): a bound that y* violates (to the solver's
    tolerance) is moved to y*'s value, so u = 0 is always feasible, and every bound is widened by
    ``slack``. Rows that Z has zeroed can never be repaired; without this the lower levels were
    infeasible by ~1e-5 near contact switches and stalled at the iteration limit (measured; quadprog
    agreed the rows were inconsistent).
    """
    AZ = A @ Z
    r = b - A @ y
    n = Z.shape[1]
    H = 2.0 * (AZ.T @ AZ + eps * np.eye(n))
    g = -2.0 * (AZ.T @ r)
    CZ = C @ Z
    Cy = C @ y
    return H, g, CZ, np.minimum(l - Cy, 0.0) - slack, np.maximum(u - Cy, 0.0) + slack, AZ


@njit(cache=True)
def _null_space_update(Z, AZ):
    """Z_i = Z_{i−1} (I − (A Z)⁺ (A Z)), the pseudo-inverse by SVD."""
    n = Z.shape[1]
    pinv = np.linalg.pinv(AZ)
    return Z @ (np.eye(n) - pinv @ AZ)


class HQPController:
    """Hierarchical QP whole-body controller with the same interface as ``ImpedanceQPController``."""

    def __init__(self, config: HQPConfig | None = None, robot: RobotModel | None = None) -> None:
        self.config = config or HQPConfig()
        self.robot = robot or load_robot_model()
        self._solvers: dict[str, TorqueQPSolver] = {}
        self.qp_failures = 0
        self.ticks = 0
        c = self.config
        self._K = np.r_[c.K_lin_per_s2, c.K_ang_per_s2]
        self._D = np.r_[c.D_lin_per_s, c.D_ang_per_s]
        self._Ks = np.array(c.K_swing_per_s2)
        self._Ds = np.array(c.D_swing_per_s)
        self._rows: dict = {}
        self._terms = empty_terms()  # per-tick workspace, as the proposed controller's
        self._fill_terms = terms_filler(self.robot, self._terms)

    def reset(self) -> None:
        """Forget warm starts and the failure count."""
        self._solvers.clear()
        self.qp_failures = 0
        self.ticks = 0

    def _solver(self, name: str, n: int) -> TorqueQPSolver:
        s = self._solvers.get(name)
        if s is None:
            s = TorqueQPSolver(self.config.max_iter, self.config.eps_abs, n_var=n)
            self._solvers[name] = s
        return s

    def compute(self, state: RobotState, reference: Reference) -> ControlOutput:
        """Torques of the 3- or 4-level cascade for ``state`` and ``reference``."""
        if not isinstance(state, RobotState) or not isinstance(reference, Reference):
            raise ValueError("compute(state, reference) needs a controllers.RobotState and a controllers.Reference")
        cfg = self.config
        t0 = time.perf_counter()
        stance = reference.stance
        key = (stance, reference.normals.tobytes())
        rows = self._rows.get(key)
        if rows is None:
            if len(self._rows) >= 64:
                self._rows.clear()
            idx = np.array([i for i in range(len(stance)) if stance[i]])
            rows = (idx, *stance_rows(reference.normals[idx], cfg.pyramid_mu))
            self._rows[key] = rows
        idx, Cs, Ts = rows
        terms = self._fill_terms(state.q, state.v, reference.normals)
        Jc = np.ascontiguousarray(terms.foot_jac[idx].reshape(-1, 18))
        drift = np.ascontiguousarray(terms.foot_drift[idx].reshape(-1))
        k = Jc.shape[0]
        n = 18 + k
        t1 = time.perf_counter()
        A1, b1, C, l, u = _feasibility_rows(terms.M, terms.h, Jc, drift, Cs, reference.f_min_N[idx],
                                            reference.f_max_N[idx], cfg.torque_limit_Nm)
        # Task rows, compiled in one call.
        swing = np.array([i for i in range(len(stance)) if not stance[i]], dtype=np.int64)
        A_torso, b_torso, A_sw, b_sw, A_tau, b_tau, e, e_dot = _task_rows(
            terms.foot_pos_jac, terms.foot_pos, terms.foot_pos_drift, terms.base_jac, terms.base_drift, terms.base_pos,
            terms.base_rot, terms.base_twist, terms.M, terms.h, Jc, Ts, np.asarray(state.v, dtype=float), swing,
            reference.torso_pos, reference.torso_rot, reference.torso_vel, reference.torso_angvel, reference.torso_acc,
            reference.torso_angacc, reference.foot_pos, reference.foot_vel, reference.foot_acc, self._K, self._D,
            self._Ks, self._Ds, cfg.force_weight, cfg.tangential_weight)
        levels: list[tuple[str, np.ndarray, np.ndarray]] = [("torso", A_torso, b_torso)]
        if len(swing):
            levels.insert(0 if cfg.swing_above_torso else 1, ("swing", A_sw, b_sw))
        levels.append(("torque", A_tau, b_tau))
        t2 = time.perf_counter()

        qp_us = 0.0
        proj_us = 0.0
        status = "PROXQP_SOLVED"
        failed = False
        # QP1: min ε‖y‖² s.t. A1 y = b1, l ≤ C y ≤ u.
        p1 = QPProblem(H=2.0 * cfg.epsilon * np.eye(n), g=np.zeros(n), A=A1, b=b1, C=C, l=l, u=u,
                       lb=np.full(n, -INF), ub=np.full(n, INF))
        ts = time.perf_counter()
        r1 = self._solver(f"qp1-{n}", n).solve(p1)
        qp1_us = 1e6 * (time.perf_counter() - ts)
        qp_us += qp1_us
        n_qps = 1
        if not r1.ok:
            failed, status = True, f"FALLBACK:QP1:{r1.status}"
            y = np.linalg.lstsq(A1, b1, rcond=None)[0]
        else:
            y = r1.x
            ts = time.perf_counter()
            Z = _null_space_update(np.eye(n), A1)
            proj_us += 1e6 * (time.perf_counter() - ts)
            for name, A, b in levels:
                ts = time.perf_counter()
                H, g, CZ, lz, uz, AZ = _level_qp(A, b, Z, y, C, l, u, cfg.epsilon if name != "torque" else cfg.epsilon_last,
                                                 cfg.inequality_slack)
                proj_us += 1e6 * (time.perf_counter() - ts)  # A Z, C Z: the level's projection into the null space
                p = QPProblem(H=H, g=g, A=None, b=None, C=CZ, l=lz, u=uz, lb=np.full(n, -INF), ub=np.full(n, INF))
                ts = time.perf_counter()
                r = self._solver(f"{name}-{n}", n).solve(p)
                qp_us += 1e6 * (time.perf_counter() - ts)
                n_qps += 1
                if not r.ok:
                    failed, status = True, f"FALLBACK:{name}:{r.status}"
                    break  # keep the solution of the levels above
                y = y + Z @ r.x
                if name != "torque":
                    ts = time.perf_counter()
                    Z = _null_space_update(Z, AZ)
                    proj_us += 1e6 * (time.perf_counter() - ts)
        if failed:
            self.qp_failures += 1
            level = logging.WARNING if self.qp_failures % 1000 == 1 else logging.DEBUG
            log.log(level, "HQP level failed at t=%.4f s (%s; %d so far)", state.t, status, self.qp_failures)
        qdd, lam = y[:18], y[18:]
        tau = np.clip(terms.M[6:] @ qdd + terms.h[6:] - Jc[:, 6:].T @ lam, -cfg.torque_limit_Nm, cfg.torque_limit_Nm)
        forces = np.zeros((len(stance), 3))
        forces[idx] = lam.reshape(-1, 3)
        self.ticks += 1
        t3 = time.perf_counter()
        self.last_solution = (qdd.copy(), lam.copy())
        return ControlOutput(
            tau=tau,
            qp_cost=float(np.linalg.norm(A_torso @ y - b_torso)),
            contact_forces=forces,
            disturbance=self._K * e,  # an acceleration [m/s², rad/s²], not a force
            compensation=np.zeros(6),
            torso_error=e,
            torso_error_rate=e_dot,
            stance=stance,
            status=status,
            qp_failed=failed,
            qp_iterations=n_qps,
            timings_us={
                "terms": 1e6 * (t1 - t0),
                "rows": 1e6 * (t2 - t1),
                "projections": proj_us,
                "qp_solve": qp_us,
                "qp1": qp1_us,  # of qp_solve: the dynamic-feasibility level (the paper's Table 1 "without QP1")
                "qps": float(n_qps),
                "total": 1e6 * (t3 - t0),
            },
        )


__all__ = ["HQPConfig", "HQPController"]
