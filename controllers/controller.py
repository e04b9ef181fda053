"""``ImpedanceQPController``: the whole controller of Xin et al. (2020), one tick at a time.

Data flow of :meth:`ImpedanceQPController.compute` (paper-math §3):

1. terms: M, h, contact / torso / swing Jacobians and drifts (``controllers.terms``);
2. projection: P (as Z Zᵀ), Ṗv, Mc⁻¹P, v̇ = G τa + g0 (7), λ = Aλ τa + bλ (35);
3. impedance: torso (6-D) and swing feet (3-D), eqs. (15)–(18), compensation (29);
4. underactuation: τs,a of (39) by (24);
5. QP (36), (37) or (38) with (30)–(32); τa,cmd = τa* + τs,a (39);
6. estimation F̂ = Kd e (26) and logging.

A QP failure never raises: the fallback is the minimum-norm motion-space torque of (24) for the full
target τm of (25), clipped to the torque limits; it is logged and counted in :attr:`qp_failures`.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from controllers.config import ControllerConfig
from controllers.estimation import Compensation, disturbance_estimate
from controllers.impedance import impedance_task, orientation_error, svd_safe_inverse
from controllers.legs import LEGS
from controllers.projection import project
from controllers.qp import TorqueQPSolver, build_qp
from controllers.reference import Reference
from controllers.robot import RobotModel, load_robot_model
from controllers.state import RobotState
from controllers.terms import compute_terms
from controllers.underactuation import minimum_norm_actuated_torque, motion_space_actuation

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ControlOutput:
    """Result of one tick.

    Attributes:
        tau: joint torques to apply (12, controller order) [N·m].
        qp_cost: ‖P Sᵀ τa,cmd − τm,target‖ (Figure 9D) [N·m]; 0 when nothing had to be traded off.
        contact_forces: predicted ground reaction force per foot, λ = Aλ τ + bλ (4×3) [N]; zero rows
            for swing legs.
        disturbance: torso wrench estimate F̂ = Kd e (26) (6) [N, N·m], world axes.
        compensation: F̂0 in use (29) (6) [N, N·m], zeros before switch-on.
        torso_error: e = x − xd of the torso (6) [m, rad]; torso_error_rate: ė (6).
        stance: the stance flags used.
        status: solver status name, or ``"FALLBACK:<status>"`` when the fallback was applied.
        qp_failed: whether the fallback was applied.
        qp_iterations: solver iterations.
        timings_us: wall-clock time per part [µs]: terms, projection, impedance, qp_build, qp_solve, total.
    """

    tau: np.ndarray
    qp_cost: float
    contact_forces: np.ndarray
    disturbance: np.ndarray
    compensation: np.ndarray
    torso_error: np.ndarray
    torso_error_rate: np.ndarray
    stance: tuple[bool, ...]
    status: str
    qp_failed: bool
    qp_iterations: int
    timings_us: dict[str, float] = field(default_factory=dict)


class ImpedanceQPController:
    """Projected inverse dynamics + Cartesian impedance + one torque QP (Xin et al. 2020).

    Args:
        config: the controller configuration.
        robot: the Pinocchio model (loaded from example-robot-data if None).
    """

    def __init__(self, config: ControllerConfig | None = None, robot: RobotModel | None = None) -> None:
        self.config = config or ControllerConfig()
        self.robot = robot or load_robot_model()
        self.data = self.robot.create_data()
        self.solver = TorqueQPSolver(self.config.qp.max_iter, self.config.qp.eps_abs)
        self.compensation = Compensation(self.config.estimation.compensation_on_s, self.config.estimation.bias_N)
        self.qp_failures = 0
        self.ticks = 0
        self._K = self.config.torso.K
        self._D = self.config.torso.D
        self._Ks = np.diag(self.config.swing.K_N_per_m)
        self._Ds = np.diag(self.config.swing.D_Ns_per_m)
        self._last_e_dot: np.ndarray | None = None

    def reset(self) -> None:
        """Forget warm starts, the sampled compensation and the failure count."""
        self.solver.reset()
        self.compensation.reset()
        self.qp_failures = 0
        self.ticks = 0

    def compute(self, state: RobotState, reference: Reference) -> ControlOutput:
        """Joint torques for ``state`` tracking ``reference`` (see the module docstring)."""
        if not isinstance(state, RobotState):
            raise ValueError(f"state must be a controllers.RobotState, got {type(state).__name__}")
        if not isinstance(reference, Reference):
            raise ValueError(f"reference must be a controllers.Reference, got {type(reference).__name__}")
        cfg = self.config
        t0 = time.perf_counter()
        stance = np.array(reference.stance)
        stance_idx = np.nonzero(stance)[0]
        swing_idx = np.nonzero(~stance)[0]
        terms = compute_terms(self.robot, self.data, state, reference.normals)
        t1 = time.perf_counter()

        Jc = terms.foot_jac[stance_idx].reshape(-1, 18)
        Jc_drift = terms.foot_drift[stance_idx].reshape(-1)
        pd = project(Jc, Jc_drift, terms.M, terms.h)
        G, g0 = pd.acceleration_map()
        A_lam, b_lam = pd.contact_force_map()
        t2 = time.perf_counter()

        # Torso task (6-D pose), eqs. (15)-(18), with compensation (29).
        e = np.r_[terms.base_pos - reference.torso_pos, orientation_error(terms.base_rot, reference.torso_rot)]
        e_dot = terms.base_twist - np.r_[reference.torso_vel, reference.torso_angvel]
        estimate = disturbance_estimate(self._K, e)
        F0 = self.compensation.offset(state.t, estimate)
        torso = impedance_task(
            pd, g0, terms.base_jac, terms.base_drift, e, e_dot,
            np.r_[reference.torso_acc, reference.torso_angacc], self._K, self._D, cfg.svd_rel_tol, F0,
        )
        if cfg.estimation.full_form:
            estimate = disturbance_estimate(self._K, e, D=self._D, e_dot=e_dot)
        b_torso = pd.Z.T @ (torso.J.T @ torso.F)  # Zᵀ τm,b

        # Swing feet (3-D each), eqs. (15)-(18).
        A = motion_space_actuation(pd.Z)
        b_swing = np.zeros(pd.Z.shape[1])
        Ys = []
        for i in swing_idx:
            J = terms.foot_pos_jac[i]
            p = terms.foot_pos[i]
            pdot = J @ state.v
            sw = impedance_task(
                pd, g0, J, terms.foot_pos_drift[i], p - reference.foot_pos[i], pdot - reference.foot_vel[i],
                reference.foot_acc[i], self._Ks, self._Ds, cfg.svd_rel_tol,
            )
            b_swing += pd.Z.T @ (J.T @ sw.F)
            Ys.append(sw.Y)
        t3 = time.perf_counter()

        # Targets of the three QP forms.
        form = cfg.qp.form
        tau_s = np.zeros(12)
        if form == "swing_nullspace" and Ys:
            Y = np.vstack(Ys)
            Lam_s = svd_safe_inverse(Y @ pd.Ms_solve(Y.T), cfg.svd_rel_tol)
            # Zᵀ N_sᵀ τm,b = b_b − Ysᵀ Λs Ys Ms⁻¹ b_b  (N_sᵀ = P − P Jsᵀ Λs Js Mc⁻¹ P), eq. (38).
            y = b_torso - Y.T @ (Lam_s @ (Y @ pd.Ms_solve(b_torso)))
            tau_s = minimum_norm_actuated_torque(pd.Z, b_swing)  # (39), form (24)
        else:
            y = b_torso + b_swing
        f_min = reference.f_min_N[stance_idx]
        f_max = reference.f_max_N[stance_idx]
        problem = build_qp(
            A, y, A_lam, b_lam, reference.normals[stance_idx], cfg.qp.pyramid_mu, f_min, f_max,
            cfg.torque_limit_Nm, cfg.qp.epsilon, cfg.qp.tangential_weight, hard=form == "hard", tau_shift=tau_s,
        )
        t4 = time.perf_counter()
        result = self.solver.solve(problem)
        t5 = time.perf_counter()

        if result.ok:
            tau_a = result.x
            status = result.status
        else:
            self.qp_failures += 1
            tau_a = minimum_norm_actuated_torque(pd.Z, b_torso + b_swing) - tau_s
            tau_a = np.clip(tau_a + tau_s, -cfg.torque_limit_Nm, cfg.torque_limit_Nm) - tau_s
            status = f"FALLBACK:{result.status}"
            log.warning("QP failed at t=%.4f s (%s); applying the clipped motion-space torque", state.t, result.status)
        tau = tau_a + tau_s
        qp_cost = float(np.linalg.norm(A @ tau_a - y))
        lam = A_lam @ tau + b_lam
        forces = np.zeros((4, 3))
        forces[stance_idx] = lam.reshape(-1, 3)
        self.ticks += 1
        t6 = time.perf_counter()
        return ControlOutput(
            tau=tau,
            qp_cost=qp_cost,
            contact_forces=forces,
            disturbance=estimate,
            compensation=np.zeros(6) if F0 is None else F0.copy(),
            torso_error=e,
            torso_error_rate=e_dot,
            stance=tuple(bool(s) for s in stance),
            status=status,
            qp_failed=not result.ok,
            qp_iterations=result.iterations,
            timings_us={
                "terms": 1e6 * (t1 - t0),
                "projection": 1e6 * (t2 - t1),
                "impedance": 1e6 * (t3 - t2),
                "qp_build": 1e6 * (t4 - t3),
                "qp_solve": 1e6 * (t5 - t4),
                "total": 1e6 * (t6 - t0),
            },
        )


__all__ = ["LEGS", "ControlOutput", "ImpedanceQPController"]
