r"""The torque QP, eqs. (30)–(39): friction pyramids, unilateral contact, torque limits, three forms.

Decision variable: the 12 actuated torques :math:`\tau_a`. Contact forces are affine in it (35),
:math:`\lambda = A_\lambda \tau_a + b_\lambda`, so (30)–(32) are linear inequalities.

* (36) hard: :math:`\min \|\tau_a\|^2` s.t. :math:`Z^T S^T \tau_a = Z^T \tau_m` (34) and (30)–(32);
  infeasible when the motion needs forces outside the cones.
* (37) trade-off: :math:`\min \|P S^T \tau_a - \tau_m\|^2 + \varepsilon\|\tau_a\|^2` s.t. (30)–(32).
  With :math:`P = ZZ^T` and :math:`\tau_m \in \mathrm{range}(P)` the cost is
  :math:`\|A\tau_a - Z^T\tau_m\|^2`, :math:`A = Z^T S^T`.
* (38) swing null space: the same with target :math:`N_s^T \tau_{m,b}` and constraints on the total
  torque :math:`\tau_a + \tau_{s,a}`; (39) adds the swing torque after the solve.

[ours] Regularisation. The tracking term fixes only the motion-space part of τa (the row space of
A); the rest, :math:`N_A = I - A^+A`, sets the internal contact forces. We regularise that part
alone: :math:`\varepsilon \|N_A \tau_a\|^2` (strict convexity, as the paper's ε) plus a small weight on
the squared tangential contact forces :math:`w_t \|T(\lambda)\|^2`, evaluated with the task part at
its unconstrained optimum :math:`A^+ y` (otherwise minimum torque alone chooses large tangential
forces and the feet creep, docs/equations.md §9 trap 3). Hence, when no constraint is active, the optimum
tracks exactly (cost 0) whatever the weights; when constraints are active, the trade-off is the
paper's.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from controllers.dynamics.linalg import cho_solve_nb, cholesky_nb
from controllers.wbc.solver_backend import proxsuite

log = logging.getLogger(__name__)

INF = 1e20
_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED


def tangent_basis(normal: np.ndarray, heading: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangents (t1, t2) of the plane with unit ``normal``; t1 follows ``heading`` if given."""
    n = normal / np.linalg.norm(normal)
    guess = np.array([1.0, 0.0, 0.0]) if heading is None else np.asarray(heading, dtype=float)
    t1 = guess - (guess @ n) * n
    if np.linalg.norm(t1) < 1e-6:
        t1 = np.array([0.0, 1.0, 0.0]) - n[1] * n
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def contact_rows(normal: np.ndarray, mu: float, diamond: bool = False) -> np.ndarray:
    """Rows C (5×3) of one foot: 4 pyramid faces (31) and nᵀλ (30), each row·λ ≥ 0 (≤ f_max for nᵀλ).

    Square (default): ``(μn ∓ t1)ᵀλ ≥ 0, (μn ∓ t2)ᵀλ ≥ 0``, i.e. |t1·λ|, |t2·λ| ≤ μ n·λ, corners on the
    diagonals at μ√2. Diamond: ``(μn ∓ t1 ∓ t2)ᵀλ ≥ 0``, i.e. |t1·λ| + |t2·λ| ≤ μ n·λ, corners on the
    tangent axes at μ and faces at μ/√2 on the diagonals: inscribed in the cone of μ.
    """
    n, t1, t2, _ = _foot_basis(normal)
    if diamond:
        return np.array([mu * n - t1 - t2, mu * n - t1 + t2, mu * n + t1 - t2, mu * n + t1 + t2, n])
    return np.array([mu * n - t1, mu * n + t1, mu * n - t2, mu * n + t2, n])


@dataclass(frozen=True)
class QPProblem:
    """``min ½ xᵀHx + gᵀx  s.t.  A x = b,  l ≤ C x ≤ u,  lb ≤ x ≤ ub`` (x = τa, 12 variables)."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray | None
    b: np.ndarray | None
    C: np.ndarray
    l: np.ndarray
    u: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    def copy(self) -> QPProblem:
        """A deep copy (a controller may reuse its problem's arrays at the next tick)."""
        return QPProblem(*(None if a is None else a.copy() for a in (self.H, self.g, self.A, self.b, self.C, self.l,
                                                                     self.u, self.lb, self.ub)))

    def violation(self, x: np.ndarray) -> float:
        """Largest constraint violation of ``x`` (0 when feasible)."""
        Cx = self.C @ x
        parts = [self.l - Cx, Cx - self.u, self.lb - x, x - self.ub]
        if self.A is not None:
            parts.append(np.abs(self.A @ x - self.b))
        return max(0.0, float(np.concatenate(parts).max()))


_ROW_CACHE: dict[tuple[bytes, float], tuple[np.ndarray, np.ndarray]] = {}
_BASIS_CACHE: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
_I12 = np.eye(12)


def _foot_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(n, t1, t2, I − n nᵀ) of a foot's unit ``normal`` (normalised), the basis of its :func:`contact_rows`, cached by
    the normal's bytes: a policy that moves μ every step rebuilds the pyramid rows (31) of the same normals, not
    their bases."""
    key = normal.tobytes()
    hit = _BASIS_CACHE.get(key)
    if hit is None:
        n = normal / np.linalg.norm(normal)
        t1, t2 = tangent_basis(n)
        if len(_BASIS_CACHE) > 256:
            _BASIS_CACHE.clear()
        hit = _BASIS_CACHE[key] = (n, t1, t2, np.eye(3) - np.outer(n, n))
    return hit


def stance_rows(normals: np.ndarray, mu: float, diamond: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Block-diagonal contact rows of the stance feet: C (5nc×3nc) of (30)–(31) and the tangential
    projector T (3nc×3nc), ``T_i = I − n_i n_iᵀ``; cached per (normals, μ, pyramid shape)."""
    key = (normals.tobytes(), float(mu), bool(diamond))
    hit = _ROW_CACHE.get(key)
    if hit is not None:
        return hit
    nc = normals.shape[0]
    C = np.zeros((5 * nc, 3 * nc))
    T = np.zeros((3 * nc, 3 * nc))
    for i in range(nc):
        C[5 * i : 5 * i + 5, 3 * i : 3 * i + 3] = contact_rows(normals[i], mu, diamond)
        T[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = _foot_basis(normals[i])[3]
    if len(_ROW_CACHE) > 256:
        _ROW_CACHE.clear()
    _ROW_CACHE[key] = (C, T)
    return C, T


@njit(cache=True)
def _qp_kernel(A_task, A_pinv, y, A_lam, b_lam, Cs, Ts, f_min, f_max, tau_limit, epsilon, w_t, tau_shift, hard):
    b_tot = b_lam + A_lam @ tau_shift
    C = Cs @ A_lam
    cb = Cs @ b_tot
    m = cb.shape[0]
    l = -cb
    u = np.full(m, INF)
    for i in range(m // 5):
        l[5 * i + 4] += f_min[i]
        u[5 * i + 4] = f_max[i] - cb[5 * i + 4]
    lb = -tau_limit - tau_shift
    ub = tau_limit - tau_shift
    tangential = Ts @ A_lam
    tangential_b = Ts @ b_tot
    if hard:
        H = 2.0 * np.eye(A_task.shape[1]) + 2.0 * w_t * (tangential.T @ tangential)
        g = 2.0 * w_t * (tangential.T @ tangential_b)
        return H, g, C, l, u, lb, ub
    N = np.eye(A_task.shape[1]) - A_pinv @ A_task  # projector onto null(A): the internal-force part
    TN = tangential @ N
    c = tangential @ (A_pinv @ y) + tangential_b
    H = 2.0 * (A_task.T @ A_task + epsilon * N) + 2.0 * w_t * (TN.T @ TN)
    g = -2.0 * (A_task.T @ y) + 2.0 * w_t * (TN.T @ c)
    return H, g, C, l, u, lb, ub


def build_qp(
    A_task: np.ndarray,
    y: np.ndarray,
    A_lam: np.ndarray,
    b_lam: np.ndarray,
    normals: np.ndarray,
    mu: float,
    f_min: np.ndarray,
    f_max: np.ndarray,
    tau_limit: float,
    epsilon: float,
    tangential_weight: float,
    hard: bool,
    tau_shift: np.ndarray | None = None,
    A_pinv: np.ndarray | None = None,
    rows: tuple[np.ndarray, np.ndarray] | None = None,
) -> QPProblem:
    """Assemble the QP of (36), (37) or (38) (pure; no solver).

    Args:
        A_task: A = Zᵀ Sᵀ ((18−k)×12).
        y: motion-space target Zᵀ τm (37) or Zᵀ N_sᵀ τm,b (38).
        A_lam, b_lam: contact-force map (35) of the stance feet (k×12, k).
        normals: terrain normal of each stance foot (nc×3).
        mu: pyramid coefficient; f_min, f_max: normal-force bounds per stance foot (nc) [N].
        tau_limit: |τ| bound [N·m].
        epsilon, tangential_weight: regularisation weights.
        hard: (36) — equality ``A τa = y`` and cost ‖τa‖².
        tau_shift: τs,a of (39); constraints then hold for τa + τs,a.
        A_pinv: A⁺ if already computed (12×(18−k)).
        rows: the contact rows and tangential projector (Cs, Ts) if already built (then ``normals`` and
            ``mu`` are not read).
    """
    Cs, Ts = rows if rows is not None else stance_rows(np.ascontiguousarray(normals, dtype=float), mu)
    A_task = np.ascontiguousarray(A_task, dtype=float)
    if A_pinv is None:
        A_pinv = np.ascontiguousarray(np.linalg.pinv(A_task, rcond=1e-6))
    shift = np.zeros(12) if tau_shift is None else np.asarray(tau_shift, dtype=float)
    H, g, C, l, u, lb, ub = _qp_kernel(
        A_task, A_pinv, np.asarray(y, dtype=float), np.ascontiguousarray(A_lam), np.asarray(b_lam, dtype=float),
        Cs, Ts, np.asarray(f_min, dtype=float), np.asarray(f_max, dtype=float), float(tau_limit), float(epsilon),
        float(tangential_weight), shift, bool(hard),
    )
    if hard:
        return QPProblem(H=H, g=g, A=A_task, b=np.asarray(y, dtype=float), C=C, l=l, u=u, lb=lb, ub=ub)
    return QPProblem(H=H, g=g, A=None, b=None, C=C, l=l, u=u, lb=lb, ub=ub)


class QPResult(NamedTuple):
    """Solution of one QP: ``x`` (None on failure), ``status`` (a proxsuite status name), iterations.

    (A named tuple: built every tick, it costs a fifth of a frozen dataclass.)"""

    x: np.ndarray | None
    status: str
    iterations: int
    violation: float

    @property
    def ok(self) -> bool:
        return self.x is not None


@njit(cache=True)
def unconstrained_minimiser(H, g, C, l, u, lb, ub, x):
    """The unconstrained minimiser x = −H⁻¹ g of ½xᵀHx + gᵀx, written into ``x``, and whether it
    satisfies ``l ≤ C x ≤ u`` and ``lb ≤ x ≤ ub`` exactly (no tolerance).

    This is the first step of Goldfarb–Idnani's dual active-set method, the paper's solver: when the
    unconstrained minimiser is feasible it is the QP's solution (convexity), with no active set.
    Cholesky in loops (12×12: no LAPACK call). False, with ``x`` unspecified, when H is not positive
    definite (a pivot ≤ 1e-12 of its diagonal entry, or NaN) or a constraint is violated.
    """
    n = H.shape[0]
    ok, L = cholesky_nb(H, 1e-12)
    if not ok:
        return False
    x[:] = cho_solve_nb(L, -g.reshape(n, 1))[:, 0]
    for i in range(n):
        if not (lb[i] <= x[i] <= ub[i]):  # also False for NaN
            return False
    for r in range(C.shape[0]):
        s = 0.0
        for k in range(n):
            s += C[r, k] * x[k]
        if not (l[r] <= s <= u[r]):
            return False
    return True


SOFT_SLACK_WEIGHT = 1e4
"""The least-violation QP's weight on its squared slacks, relative to the largest diagonal entry of the QP's Hessian:
a newton of constraint violation costs 10⁴ times what a unit of the tracking cost's largest direction costs, so the
slacks are driven to the smallest violation the torque limits allow before tracking counts."""


def soft_problem(p: QPProblem, slack_weight: float = SOFT_SLACK_WEIGHT) -> QPProblem:
    """[ours] The least-violation form of ``p``, always feasible: variables (x, s) with s one slack per inequality row,

        min ½ xᵀHx + gᵀx + ½ ρ ‖s‖²   s.t.   l ≤ C x + s ≤ u,   lb ≤ x ≤ ub   (the torque limits stay hard),

    ρ = ``slack_weight`` · max diag of the x block. An equality A x = b of the hard form (36) first joins the cost as
    ½ w ‖A x − b‖², w = ``slack_weight`` · max diag(H): the priorities are the contact rows, then the motion target,
    then the norm. Its solution's x satisfies the contact constraints (30)–(32) wherever the torque limits allow and
    violates them least (in the weighted 2-norm) where they do not; proxsuite reports an infeasible ``p`` instead.
    """
    n, m = p.H.shape[0], p.C.shape[0]
    H = np.zeros((n + m, n + m))
    H[:n, :n] = p.H
    g = np.zeros(n + m)
    g[:n] = p.g
    if p.A is not None:
        w = slack_weight * max(float(np.max(np.diag(p.H))), 1e-9)
        H[:n, :n] += w * p.A.T @ p.A
        g[:n] -= w * p.A.T @ p.b
    rho = slack_weight * max(float(np.max(np.diag(H[:n, :n]))), 1e-9)
    H[n:, n:] = rho * np.eye(m)
    C = np.hstack([p.C, np.eye(m)])
    lb = np.concatenate([p.lb, np.full(m, -INF)])
    ub = np.concatenate([p.ub, np.full(m, INF)])
    return QPProblem(H=H, g=g, A=None, b=None, C=C, l=p.l.copy(), u=p.u.copy(), lb=lb, ub=ub)


UNCONSTRAINED = "UNCONSTRAINED_OPTIMUM"
"""Status of a QP whose unconstrained minimiser was feasible (solved without proxsuite, 0 iterations)."""


class TorqueQPSolver:
    """Dense proxsuite solver, one warm-started instance per problem shape (number of stance feet).

    ``solve`` never raises on solver trouble: a non-converged or infeasible problem returns a result
    with ``x = None`` and the solver's status, and the caller applies its documented fallback.

    ``unconstrained_first`` (default): a problem without equality constraints whose unconstrained
    minimiser −H⁻¹g violates no constraint is solved by that minimiser (status ``UNCONSTRAINED_OPTIMUM``,
    exact, ~2 µs; Goldfarb–Idnani's first step) and proxsuite is not called. On the static walk that is
    ~90 % of the proposed controller's ticks (the others have an active friction, force or torque
    bound); proxsuite's answer on those ticks differed from the exact one by up to 1e-4 N·m (its
    tolerance is on residuals, measured).

    ``precondition`` turns on proxsuite's Ruiz equilibration (computed at ``init``, kept through the
    warm-started updates). Off by default for both controllers: on their QPs (12 to 42 variables) it
    cost more than it saved (P.C. solve 36 → 29 µs median, HQP 195 → 183 µs, same iterations and
    residuals, measured on the benchmark walk).
    """

    def __init__(self, max_iter: int = 200, eps_abs: float = 1e-7, n_var: int = 12, precondition: bool = False,
                 unconstrained_first: bool = True, max_iter_after_failure: int | None = None) -> None:
        self.max_iter = max_iter
        self.max_iter_after_failure = max_iter if max_iter_after_failure is None else max_iter_after_failure
        """proxsuite's bound while the previous problem failed (a falling robot's QPs: see QPConfig)."""
        self._failed_last = False
        self.eps_abs = eps_abs
        self.n_var = n_var
        self.precondition = precondition
        self.unconstrained_first = unconstrained_first
        self.record: list[QPProblem] | None = None  # when a list, every solved problem is appended (benchmarks)
        self._qps: dict[tuple[int, int], proxsuite.proxqp.dense.QP] = {}
        self._warm_key: tuple[int, int] | None = None  # shape of the last problem, if proxsuite solved it
        self._x = np.empty(n_var)

    def reset(self) -> None:
        """Drop the warm-start state."""
        self._qps.clear()
        self._warm_key = None
        self._failed_last = False

    def _new_qp(self, p: QPProblem, n_eq: int, n_in: int, max_iter: int | None = None,
                precondition: bool | None = None) -> proxsuite.proxqp.dense.QP:
        """A proxsuite instance initialised on ``p`` (its own number of variables), warm-started by its previous
        result; ``max_iter`` and ``precondition`` default to the solver's."""
        qp = proxsuite.proxqp.dense.QP(p.H.shape[0], n_eq, n_in, True)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.max_iter if max_iter is None else max_iter
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.settings.verbose = False
        qp.init(p.H, p.g, p.A, p.b, p.C, p.l, p.u, p.lb, p.ub, self.precondition if precondition is None else precondition)
        return qp

    def solve(self, p: QPProblem) -> QPResult:
        """Solve ``p``: by its unconstrained minimiser when that is feasible (``unconstrained_first``), else
        by proxsuite: a warm-started ``update()`` when proxsuite solved the previous problem and it had
        this shape, a fresh ``init()`` otherwise (a stale warm start from an earlier stance phase made
        proxsuite report false primal infeasibility), and one cold retry before reporting failure. While the previous
        problem failed, proxsuite's bound is ``max_iter_after_failure``."""
        if self.record is not None:
            self.record.append(p.copy())
        n_eq = 0 if p.A is None else p.A.shape[0]
        n_in = p.C.shape[0]
        key = (n_eq, n_in)
        # Warm only from proxsuite's result of the previous problem, of this shape: one from an earlier
        # stance phase, or older than the last tick (its multipliers of rows no longer active), answered
        # "solved" 0.045 off the optimum on the test sequence of tests/test_qp.py (0.3 on unrelated problems).
        warm_key, self._warm_key = self._warm_key, None
        x = self._x
        if n_eq == 0 and self.unconstrained_first and unconstrained_minimiser(p.H, p.g, p.C, p.l, p.u, p.lb, p.ub, x):
            self._failed_last = False
            return QPResult(x=x.copy(), status=UNCONSTRAINED, iterations=0, violation=0.0)
        qp = self._qps.get(key)
        warm = qp is not None and warm_key == key
        if warm:
            qp.update(p.H, p.g, p.A, p.b, p.C, p.l, p.u, p.lb, p.ub, False)
        else:
            qp = self._new_qp(p, n_eq, n_in)
            self._qps[key] = qp
        self._warm_key = key
        qp.settings.max_iter = self.max_iter_after_failure if self._failed_last else self.max_iter
        qp.solve()
        result = self._result(qp, p)
        if result.x is None and warm:
            qp = self._new_qp(p, n_eq, n_in)
            self._qps[key] = qp
            qp.solve()
            result = self._result(qp, p)
        if result.x is None:
            self._qps.pop(key, None)
        self._failed_last = result.x is None
        return result

    def solve_least_violation(self, p: QPProblem) -> QPResult:
        """Solve :func:`soft_problem` of ``p`` (a problem :meth:`solve` reported failed): ``x`` is the 12 torques of
        its solution (None if proxsuite failed on it too), ``violation`` how far they violate ``p``'s constraints.
        A fresh proxsuite instance, cold: this runs only on the ticks whose QP failed."""
        soft = soft_problem(p)
        qp = self._new_qp(soft, 0, soft.C.shape[0], max_iter=max(self.max_iter, 1000), precondition=True)
        qp.solve()
        info = qp.results.info
        x = qp.results.x[:self.n_var]
        if info.status != _SOLVED or not math.isfinite(x @ x):
            return QPResult(x=None, status=f"SOFT_{info.status.name}", iterations=int(info.iter), violation=np.inf)
        return QPResult(x=x.copy(), status="SOFT_SOLVED", iterations=int(info.iter), violation=p.violation(x))

    def _result(self, qp: proxsuite.proxqp.dense.QP, p: QPProblem) -> QPResult:
        info = qp.results.info
        x = qp.results.x
        # x·x is finite iff every entry is (and none is beyond 1e154, which no torque is): one dot product
        # instead of an element-wise test.
        if info.status == _SOLVED and math.isfinite(x @ x):
            # proxsuite's SOLVED means a primal residual below eps_abs: no second check needed.
            return QPResult(x=x.copy(), status="PROXQP_SOLVED", iterations=info.iter, violation=0.0)
        violation = p.violation(x) if np.isfinite(x).all() else np.inf
        status = info.status.name if info.status != _SOLVED else "PROXQP_NONFINITE_SOLUTION"
        return QPResult(x=None, status=status, iterations=int(info.iter), violation=float(violation))
