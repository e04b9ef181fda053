"""The controller's equations hold, each against an independent computation (docs/equations.md §2)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controllers.dynamics.terms import compute_terms
from controllers.state import RobotState
from controllers.wbc.impedance import impedance_task, svd_safe_inverse, torso_motion_space_inertia
from controllers.wbc.projection import constraint_inertia, project, projector
from controllers.wbc.underactuation import (
    minimum_norm_actuated_torque,
    motion_space_actuation,
    selection_matrix,
    underactuation_consistent_torque,
)

UP = np.tile([0.0, 0.0, 1.0], (4, 1))


def _random_state(robot, seed):
    rng = np.random.default_rng(seed)
    q = np.array(robot.nominal_q)
    q[:3] = [0.0, 0.0, 0.48]
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rng.uniform(-0.2, 0.2, 3))).coeffs()
    q[7:] += rng.uniform(-0.3, 0.3, 12)
    v = rng.normal(0.0, 0.5, 18)
    return RobotState(q=q, v=v), rng


def _setup(robot, seed, stance=(0, 1, 2, 3)):
    state, rng = _random_state(robot, seed)
    terms = compute_terms(robot, state, UP)
    idx = list(stance)
    Jc = terms.foot_jac[idx].reshape(-1, 18)
    drift = terms.foot_drift[idx].reshape(-1)
    return state, terms, Jc, drift, project(Jc, drift, terms.M, terms.h), rng


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("stance", [(0, 1, 2, 3), (0, 2, 3)])
def test_projector_is_symmetric_idempotent_and_annihilates_the_contact_jacobian(robot, seed, stance):
    _, _, Jc, _, pd, _ = _setup(robot, seed, stance)
    P = pd.P
    np.testing.assert_allclose(P, P.T, atol=1e-12)
    np.testing.assert_allclose(P @ P, P, atol=1e-12)
    np.testing.assert_allclose(Jc @ P, 0.0, atol=1e-12)
    np.testing.assert_allclose(P, projector(Jc), atol=1e-10)
    assert np.linalg.matrix_rank(P) == 18 - 3 * len(stance)


@pytest.mark.parametrize("seed", range(5))
def test_factorised_inverse_of_the_constraint_inertia_matches_the_literal_one(robot, seed):
    _, terms, Jc, _, pd, rng = _setup(robot, seed, (1, 2, 3))
    Mc = constraint_inertia(projector(Jc), terms.M)
    u = rng.normal(size=18)
    np.testing.assert_allclose(pd.Mc_inv(u), np.linalg.solve(Mc, u), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(pd.Mc_inv_P(), np.linalg.solve(Mc, pd.P), atol=1e-8)
    # Spec identities: P Mc = P M and (I - P) Mc = I - P.
    P = pd.P
    np.testing.assert_allclose(P @ Mc, P @ terms.M, atol=1e-10)
    np.testing.assert_allclose((np.eye(18) - P) @ Mc, np.eye(18) - P, atol=1e-10)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("stance", [(0, 1, 2, 3), (0, 1, 3)])
def test_constrained_accelerations_of_eq7_match_pinocchio_forward_dynamics(robot, seed, stance):
    state, terms, Jc, drift, pd, rng = _setup(robot, seed, stance)
    tau = rng.uniform(-30, 30, 12)
    G, g0 = pd.acceleration_map()
    a = G @ tau + g0
    data = robot.create_data()
    a_pin = pin.forwardDynamics(robot.model, data, state.q, state.v, np.r_[np.zeros(6), tau], Jc, drift)
    np.testing.assert_allclose(a, a_pin, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(Jc @ a + drift, 0.0, atol=1e-8)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("stance", [(0, 1, 2, 3), (1, 2, 3)])
def test_contact_forces_of_eq35_match_the_kkt_solution(robot, seed, stance):
    state, terms, Jc, drift, pd, rng = _setup(robot, seed, stance)
    tau = rng.uniform(-30, 30, 12)
    A_lam, b_lam = pd.contact_force_map()
    lam = A_lam @ tau + b_lam
    k = Jc.shape[0]
    KKT = np.block([[terms.M, -Jc.T], [Jc, np.zeros((k, k))]])
    rhs = np.r_[np.r_[np.zeros(6), tau] - terms.h, -drift]
    sol = np.linalg.solve(KKT, rhs)
    np.testing.assert_allclose(lam, sol[18:], rtol=1e-7, atol=1e-6)
    # Literal eq. (9) as a cross-check.
    P = projector(Jc)
    Mc = constraint_inertia(P, terms.M)
    S = selection_matrix()
    Bt = S.T @ tau
    Pdv = -(Jc.T @ np.linalg.solve(Jc @ Jc.T, drift))
    lam9 = np.linalg.solve(Jc @ Jc.T, Jc) @ (np.eye(18) - P) @ (
        terms.M @ np.linalg.solve(Mc, P @ Bt - P @ terms.h + Pdv) + terms.h - Bt
    )
    np.testing.assert_allclose(lam, lam9, rtol=1e-7, atol=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_underactuation_fix_has_zero_base_rows_and_keeps_the_motion_space_torque(robot, seed):
    _, terms, Jc, _, pd, rng = _setup(robot, seed, (0, 1, 2))
    F = rng.normal(size=6) * 50
    tau_x = terms.base_jac.T @ F
    P = pd.P
    tau23 = underactuation_consistent_torque(P, tau_x)
    np.testing.assert_allclose(tau23[:6], 0.0, atol=1e-9)
    np.testing.assert_allclose(P @ tau23, P @ tau_x, atol=1e-9)
    tau_a = minimum_norm_actuated_torque(pd.Z, pd.Z.T @ tau_x)  # eq. (24)
    np.testing.assert_allclose(P @ selection_matrix().T @ tau_a, P @ tau_x, atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("stance", [(0, 1, 2, 3), (0, 2, 3)])
def test_torso_impedance_law_gives_the_desired_closed_loop(robot, seed, stance):
    """With τ from (18) and (24): Λc ë + Dd ė + Kd e = 0, i.e. ẍ = ẍd − Λc⁻¹ (Dd ė + Kd e)."""
    state, terms, Jc, drift, pd, rng = _setup(robot, seed, stance)
    G, g0 = pd.acceleration_map()
    e, e_dot, acc_d = rng.normal(size=6) * 0.02, rng.normal(size=6) * 0.1, rng.normal(size=6)
    K, D = np.array([1000.0] * 3 + [300.0] * 3), np.array([250.0] * 3 + [30.0] * 3)
    task = impedance_task(pd, g0, terms.base_jac, terms.base_drift, e, e_dot, acc_d, K, D, 1e-9)
    assert not task.singular
    tau = minimum_norm_actuated_torque(pd.Z, pd.Z.T @ terms.base_jac.T @ task.F)
    xdd = terms.base_jac @ (G @ tau + g0) + terms.base_drift
    np.testing.assert_allclose(task.Lam @ (xdd - acc_d) + D * e_dot + K * e, 0.0, atol=1e-6)
    np.testing.assert_allclose(task.Lam, np.linalg.inv(terms.base_jac @ pd.Mc_inv_P() @ terms.base_jac.T), rtol=1e-8)


@pytest.mark.parametrize("seed", range(3))
def test_swing_null_space_projector_keeps_torso_torque_away_from_the_swing_foot(robot, seed):
    """Js Mc⁻¹ P N_sᵀ = 0 with N_sᵀ = P − P Jsᵀ Λs Js Mc⁻¹ P (eq. 38)."""
    _, terms, _, _, pd, _ = _setup(robot, seed, (1, 2, 3))
    Js = terms.foot_pos_jac[0]
    McP = pd.Mc_inv_P()
    Lam_s = svd_safe_inverse(Js @ McP @ Js.T, 1e-12)
    Ns_T = pd.P - pd.P @ Js.T @ Lam_s @ Js @ McP
    np.testing.assert_allclose(Js @ McP @ Ns_T, 0.0, atol=1e-8)


def test_motion_space_actuation_has_full_row_rank_for_proper_stances(robot):
    for stance, rank in (((0, 1, 2, 3), 6), ((0, 1, 2), 9)):
        _, _, _, _, pd, _ = _setup(robot, 0, stance)
        assert np.linalg.matrix_rank(motion_space_actuation(pd.Z)) == rank


@pytest.mark.parametrize("seed", range(3))
def test_contact_jacobian_and_drift_match_finite_differences(robot, seed):
    state, rng = _random_state(robot, seed)
    a = rng.normal(size=18)
    dt = 1e-7
    t0 = compute_terms(robot, state, UP)
    moved = RobotState(q=pin.integrate(robot.model, state.q, state.v * dt), v=state.v + a * dt)
    t1 = compute_terms(robot, moved, UP)
    for J0, J1, drift in ((t0.foot_jac, t1.foot_jac, t0.foot_drift), (t0.foot_pos_jac, t1.foot_pos_jac, t0.foot_pos_drift)):
        vel0 = np.einsum("kij,j->ki", J0, state.v)
        vel1 = np.einsum("kij,j->ki", J1, moved.v)
        np.testing.assert_allclose((vel1 - vel0) / dt, np.einsum("kij,j->ki", J0, a) + drift, atol=2e-5)
    np.testing.assert_allclose((t1.foot_pos - t0.foot_pos) / dt, np.einsum("kij,j->ki", t0.foot_pos_jac, state.v), atol=2e-5)
    base_acc = (t1.base_jac @ moved.v - t0.base_jac @ state.v) / dt
    np.testing.assert_allclose(base_acc, t0.base_jac @ a + t0.base_drift, atol=2e-5)


def test_compiled_rotation_logarithm_equals_pinocchios_log3_near_zero_and_pi_too():
    from controllers.wbc.impedance import log3_nb

    rng = np.random.default_rng(7)
    angles = [*rng.uniform(0.0, np.pi, 100), 0.0, 1e-9, 1e-5, 1e-4, 2e-4, np.pi - 2e-3, np.pi - 1e-3, np.pi - 1e-5]
    for theta in angles:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = pin.exp3(theta * axis)
        tol = 1e-12 if theta < np.pi - 1e-2 else 1e-7  # arccos near −1 loses half the digits, in both
        np.testing.assert_allclose(log3_nb(R), pin.log3(R), atol=tol, err_msg=f"theta={theta}")


@pytest.mark.parametrize("n", [3, 6, 9])
def test_svd_safe_inverse_equals_the_eigendecomposition_pseudo_inverse_at_every_conditioning(n):
    rng = np.random.default_rng(n)
    rel_tol = 1e-6
    for log_cond in (0, 3, 5, 5.9, 6.1, 8, 15.5):  # decades from the largest to the smallest eigenvalue
        V = np.linalg.qr(rng.normal(size=(n, n)))[0]
        w = np.logspace(0, -log_cond, n) * 50.0
        Phi = (V * w) @ V.T
        kept = np.where(w > rel_tol * w.max(), 1.0 / w, 0.0)
        expected = (V * kept) @ V.T
        got = svd_safe_inverse(Phi, rel_tol)
        np.testing.assert_allclose(got, expected, rtol=1e-7, atol=1e-7 * np.abs(expected).max())
    # Rank-deficient (a task direction the motion space cannot move): the dropped direction stays dropped.
    u = rng.normal(size=(n, 2))
    Phi = u @ u.T
    got = svd_safe_inverse(Phi, rel_tol)
    np.testing.assert_allclose(Phi @ got @ Phi, Phi, atol=1e-9 * np.abs(Phi).max())
    assert np.linalg.matrix_rank(got, tol=1e-9 * np.abs(got).max()) == 2


def test_triangular_and_cholesky_solves_equal_numpys_also_on_transposed_views():
    from controllers.dynamics.linalg import (
        cho_solve_inplace,
        cho_solve_nb,
        cholesky_nb,
        solve_lower_inplace,
        solve_lower_nb,
        solve_upper_inplace,
        solve_upper_nb,
    )

    rng = np.random.default_rng(7)
    n, m = 9, 13
    G = rng.normal(size=(n, n))
    S = G @ G.T + n * np.eye(n)
    ok, L = cholesky_nb(S, 0.0)
    assert ok
    B = rng.normal(size=(n, m))
    np.testing.assert_allclose(solve_lower_nb(L, B), np.linalg.solve(L, B), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(solve_upper_nb(np.ascontiguousarray(L.T), B), np.linalg.solve(L.T, B), rtol=1e-12,
                               atol=1e-12)
    X = B.copy()
    solve_lower_inplace(L, X)
    np.testing.assert_allclose(X, np.linalg.solve(L, B), rtol=1e-12, atol=1e-12)
    X = B.copy()
    solve_upper_inplace(L.T, X)
    np.testing.assert_allclose(X, np.linalg.solve(L.T, B), rtol=1e-12, atol=1e-12)
    X = B.copy()
    cho_solve_inplace(L, X)
    np.testing.assert_allclose(X, np.linalg.solve(S, B), rtol=1e-10, atol=1e-12)
    B0 = B.copy()
    np.testing.assert_array_equal(cho_solve_nb(L, B), X)
    np.testing.assert_array_equal(B, B0)  # cho_solve_nb leaves its input alone


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("stance", [(0, 1, 2, 3), (0, 2, 3)])
def test_torso_motion_space_inertia_is_eq_15_from_the_literal_constraint_inertia(robot, seed, stance):
    state, terms, Jc, _, _, _ = _setup(robot, seed, stance)
    P = projector(Jc)
    Mc_inv_P = np.linalg.solve(constraint_inertia(P, terms.M), P)
    expected = np.linalg.inv(terms.base_jac @ Mc_inv_P @ terms.base_jac.T)
    flags = [i in stance for i in range(4)]
    Lam = torso_motion_space_inertia(robot, state.q, UP, flags)
    np.testing.assert_allclose(Lam, expected, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(Lam, Lam.T, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(Lam) > 0)
