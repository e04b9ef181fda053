"""Two stance feet (a trot's diagonal pair) in the robot's own standing posture: the controller's torques are
finite, satisfy the equations of motion with the contact forces it predicts, and leave both swing legs' closed
loop exact (the swing null space of (38)). Checked with Pinocchio's own algorithms and literal projectors."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.dynamics.terms import compute_terms_pinocchio
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.wbc.pc import ImpedanceQPController

UP = np.tile([0.0, 0.0, 1.0], (4, 1))
DIAGONALS = [(True, False, False, True), (False, True, True, False)]


def _two_stance_tick(robot, stance, seed):
    rng = np.random.default_rng(seed)
    q = np.array(robot.nominal_q)
    q[2] = 0.48
    state = RobotState(q=q, v=rng.normal(0.0, 0.05, 18))
    terms = compute_terms_pinocchio(robot, robot.create_data(), state, UP)
    foot_ref = terms.foot_pos + [0.0, 0.0, 0.03]  # lift both swing feet by 3 cm
    ref = Reference(stance=stance, torso_pos=terms.base_pos + [0.0, 0.0, 0.005], torso_rot=np.eye(3),
                    foot_pos=foot_ref, normals=UP)
    controller = ImpedanceQPController(robot=robot)
    return state, terms, ref, controller.compute(state, ref)


def _kkt(terms, stance, tau):
    """Forward dynamics under the stance constraint: M v̇ + h = Sᵀτ + Jcᵀλ, Jc v̇ + J̇c v = 0."""
    idx = [i for i in range(4) if stance[i]]
    Jc = terms.foot_jac[idx].reshape(-1, 18)
    k = Jc.shape[0]
    S = np.hstack([np.zeros((12, 6)), np.eye(12)])
    K = np.block([[terms.M, -Jc.T], [Jc, np.zeros((k, k))]])
    sol = np.linalg.solve(K, np.r_[S.T @ tau - terms.h, -terms.foot_drift[idx].reshape(-1)])
    return sol[:18], sol[18:], Jc


@pytest.mark.parametrize("stance", DIAGONALS)
@pytest.mark.parametrize("seed", [0, 1])
def test_two_stance_torques_satisfy_the_equations_of_motion_with_the_predicted_forces(robot, stance, seed):
    state, terms, ref, out = _two_stance_tick(robot, stance, seed)
    assert np.isfinite(out.tau).all() and not out.qp_failed
    assert np.abs(out.tau).max() <= 40.0 + 1e-9
    vdot, lam, _ = _kkt(terms, stance, out.tau)
    idx = [i for i in range(4) if stance[i]]
    np.testing.assert_allclose(out.contact_forces[idx].ravel(), lam, atol=1e-6)
    np.testing.assert_array_equal(out.contact_forces[[i for i in range(4) if not stance[i]]], 0.0)
    # Two feet carry the robot's weight (plus the inertial forces of the moving legs): Σλz ≈ m·g.
    assert abs(lam[2::3].sum() - robot.mass * 9.81) < 0.25 * robot.mass * 9.81


@pytest.mark.parametrize("stance", DIAGONALS)
@pytest.mark.parametrize("seed", [0, 1])
def test_both_swing_legs_follow_their_impedance_law_exactly_in_two_stance(robot, stance, seed):
    """Λs ës + Ds ės + Ks es = 0 for the stacked swing task (the swing null-space condition: neither the torso's
    QP torque nor the unactuated rotation about the feet's line accelerates a swing foot)."""
    state, terms, ref, out = _two_stance_tick(robot, stance, seed)
    assert out.status == "UNCONSTRAINED_OPTIMUM"  # nothing traded off, so the closed loop is exact
    vdot, _, Jc = _kkt(terms, stance, out.tau)
    swing = [i for i in range(4) if not stance[i]]
    Js = np.vstack([terms.foot_pos_jac[i] for i in swing])
    a_s = Js @ vdot + np.concatenate([terms.foot_pos_drift[i] for i in swing])
    e_s = np.concatenate([terms.foot_pos[i] - ref.foot_pos[i] for i in swing])
    # Literal projector and constraint inertia, eqs. (2)-(6), (15): Λs⁻¹ = Js Mc⁻¹ P Jsᵀ.
    P = np.eye(18) - np.linalg.pinv(Jc) @ Jc
    Mc = P @ terms.M + np.eye(18) - P
    Phi = Js @ np.linalg.solve(Mc, P) @ Js.T
    a_des = -Phi @ (60.0 * (Js @ state.v) + 1000.0 * e_s)
    np.testing.assert_allclose(a_s, a_des, atol=1e-6 * max(1.0, np.abs(a_des).max()))
    assert np.abs(a_s).max() > 10.0  # the swing feet are really driven (3 cm errors)


def test_two_stance_leaves_one_unactuated_motion_direction(robot):
    """rank(Jcb) = 5 for two point feet: the motion-space actuation A = Zᵀ Sᵀ (12×12) has rank 11."""
    from controllers.wbc.projection import project
    from controllers.wbc.underactuation import MotionSpaceActuation, actuation_rank

    _, terms, _, _ = _two_stance_tick(robot, DIAGONALS[0], 0)
    Jc = terms.foot_jac[[0, 3]].reshape(-1, 18)
    assert np.linalg.matrix_rank(Jc[:, :6]) == 5
    pd = project(Jc, terms.foot_drift[[0, 3]].reshape(-1), terms.M, terms.h)
    act = MotionSpaceActuation(pd.Z)
    assert act.A.shape == (12, 12) and actuation_rank(act.A) == 11
    assert np.isfinite(act.pinv).all() and np.abs(act.pinv).max() < 1e3


def test_the_rank_one_pseudo_inverse_equals_the_eigendecomposition_and_refuses_a_larger_rank_loss():
    """(24) with a diagonal pair: A = Zᵀ Sᵀ loses exactly one rank; the inverse-iteration shortcut must give the
    eigendecomposition's A⁺ and null direction, and hand a matrix that lost two ranks back to it."""
    from controllers.wbc.tick import _rank_deficient_pinv, _rank_one_deficient_pinv

    rng = np.random.default_rng(3)
    U, S, Vt = np.linalg.svd(rng.normal(size=(12, 12)))
    S[-1] = 0.0
    A = (U * S) @ Vt
    ok, A_pinv, u = _rank_one_deficient_pinv(A, A @ A.T)
    ref_pinv, ref_u = _rank_deficient_pinv(A, A @ A.T, 1e-9)
    assert ok
    np.testing.assert_allclose(A_pinv, ref_pinv, atol=1e-12)
    np.testing.assert_allclose(A_pinv, np.linalg.pinv(A, rcond=1e-9), atol=1e-12)
    assert abs(abs(float(u[:, 0] @ ref_u[:, 0])) - 1.0) < 1e-12
    S[-2] = 0.0
    A2 = (U * S) @ Vt
    assert not _rank_one_deficient_pinv(A2, A2 @ A2.T)[0]
