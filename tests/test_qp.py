"""The torque QP respects every physical row, trades tracking for feasibility, and fails safely."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers.dynamics.terms import compute_terms
from controllers.reference import Reference
from controllers.state import RobotState
from controllers.wbc.config import ControllerConfig, QPConfig
from controllers.wbc.pc import ImpedanceQPController
from controllers.wbc.qp import contact_rows

UP = np.tile([0.0, 0.0, 1.0], (4, 1))


def _standing_state(robot):
    q = np.array(robot.nominal_q)
    q[2] = 0.48
    return RobotState(q=q, v=np.zeros(18))


def _reference(robot, state, offset=(0.0, 0.0, 0.0), stance=(True, True, True, True)):
    terms = compute_terms(robot, state, UP)
    return Reference(stance=stance, torso_pos=terms.base_pos + np.array(offset), torso_rot=np.eye(3))


def _controller(robot, **qp):
    return ImpedanceQPController(ControllerConfig(qp=QPConfig(**qp)), robot)


@pytest.mark.parametrize("stance", [(True, True, True, True), (True, False, True, True)])
def test_qp_solution_satisfies_every_friction_unilateral_and_torque_row(robot, stance):
    state = _standing_state(robot)
    ctrl = _controller(robot, mu=0.3)
    out = ctrl.compute(state, _reference(robot, state, offset=(0.03, -0.02, 0.01), stance=stance))
    assert not out.qp_failed, out.status
    assert np.all(np.abs(out.tau) <= ctrl.config.torque_limit_Nm + 1e-6)
    for i, in_stance in enumerate(stance):
        lam = out.contact_forces[i]
        if not in_stance:
            assert np.all(lam == 0.0)
            continue
        rows = contact_rows(UP[i], 0.3)
        assert np.all(rows[:4] @ lam >= -1e-5), f"foot {i} leaves its friction pyramid: {lam}"
        assert rows[4] @ lam >= ctrl.config.qp.f_min_N - 1e-5


def test_tradeoff_cost_is_zero_when_nothing_is_active_and_grows_when_mu_is_tiny(robot):
    state = _standing_state(robot)
    ref = _reference(robot, state, offset=(0.04, 0.0, 0.0))  # asks for ~40 N forward
    costs = {mu: _controller(robot, mu=mu, form="tradeoff").compute(state, ref).qp_cost for mu in (0.5, 0.05, 0.01)}
    assert costs[0.5] < 0.05, costs
    assert costs[0.05] > 10 * costs[0.5] + 0.5, costs
    assert costs[0.01] > costs[0.05], costs


def test_hard_equality_form_reports_infeasible_where_the_tradeoff_form_still_solves(robot):
    state = _standing_state(robot)
    ref = _reference(robot, state, offset=(0.04, 0.0, 0.0))
    hard = _controller(robot, mu=0.02, form="hard")
    out_hard = hard.compute(state, ref)
    assert out_hard.qp_failed and out_hard.status.startswith("FALLBACK:")
    assert hard.qp_failures == 1
    assert np.all(np.isfinite(out_hard.tau)) and np.all(np.abs(out_hard.tau) <= 40.0 + 1e-9)
    out_soft = _controller(robot, mu=0.02, form="tradeoff").compute(state, ref)
    assert not out_soft.qp_failed and out_soft.qp_cost > 1.0
    # Feasible case: the hard form solves and tracks exactly.
    out_ok = _controller(robot, mu=0.5, form="hard").compute(state, ref)
    assert not out_ok.qp_failed and out_ok.qp_cost < 1e-5


def test_swing_nullspace_form_equals_the_tradeoff_form_in_four_stance(robot):
    state = _standing_state(robot)
    ref = _reference(robot, state, offset=(0.01, 0.01, -0.01))
    a = _controller(robot, form="swing_nullspace").compute(state, ref)
    b = _controller(robot, form="tradeoff").compute(state, ref)
    np.testing.assert_allclose(a.tau, b.tau, atol=1e-6)


def test_a_downward_torso_error_is_estimated_as_the_stiffness_times_the_error(robot):
    state = _standing_state(robot)
    ref = _reference(robot, state, offset=(0.0, 0.0, 0.03))  # torso 3 cm below its reference
    out = _controller(robot).compute(state, ref)
    np.testing.assert_allclose(out.disturbance[:3], [0.0, 0.0, -1000.0 * 0.03], atol=1e-9)


def test_inner_pyramid_is_the_outer_one_shrunk_by_sqrt2():
    cfg = QPConfig(mu=0.4, pyramid="inner")
    assert cfg.pyramid_mu == pytest.approx(0.4 / np.sqrt(2))
    assert dataclasses.replace(cfg, pyramid="outer").pyramid_mu == 0.4


def test_diamond_pyramid_admits_mu_along_the_tangent_axes_and_mu_over_sqrt2_on_the_diagonals():
    from controllers.wbc.qp import tangent_basis

    n = np.array([np.sin(0.5), 0.0, np.cos(0.5)])  # a tilted plane
    t1, t2 = tangent_basis(n)
    mu = 0.7
    C = contact_rows(n, mu, diamond=True)
    ok = lambda lam: np.all(C[:4] @ lam >= -1e-12)  # noqa: E731
    assert ok(n + mu * t1) and ok(n - mu * t2)
    assert not ok(n + 1.01 * mu * t1)
    d = (t1 + t2) / np.sqrt(2.0)
    assert ok(n + mu / np.sqrt(2.0) * d) and not ok(n + 1.01 * mu / np.sqrt(2.0) * d)
    # Inscribed in the cone of mu: every vertex direction has ratio exactly mu, nothing beyond.
    for lam in (n + mu * t1, n + mu * t2):
        assert np.linalg.norm(lam - (lam @ n) * n) / (lam @ n) == pytest.approx(mu)
    assert QPConfig(mu=mu, pyramid="diamond").pyramid_mu == mu


def _random_qp(rng, n_in=20, active=False):
    """A strictly convex QP in 12 variables with ``l ≤ C x`` rows and box bounds; with ``active`` the
    unconstrained minimiser is cut off by a row."""
    from controllers.wbc.qp import INF, QPProblem

    B = rng.normal(size=(12, 12))
    H = B @ B.T / 12 + np.eye(12)  # well conditioned: proxsuite's residual tolerance bounds its solution error
    g = rng.normal(size=12)
    x_free = np.linalg.solve(H, -g)
    C = rng.normal(size=(n_in, 12))
    l = C @ x_free - rng.uniform(0.1, 1.0, n_in)  # every row inactive at x_free ...
    if active:
        l[0] = C[0] @ x_free + 0.5  # ... except this one
    return QPProblem(H=H, g=g, A=None, b=None, C=C, l=l, u=np.full(n_in, INF), lb=np.full(12, -50.0),
                     ub=np.full(12, 50.0))


def test_a_feasible_unconstrained_minimiser_is_the_qp_solution_without_calling_proxsuite():
    from controllers.wbc.qp import UNCONSTRAINED, TorqueQPSolver

    rng = np.random.default_rng(3)
    first, plain = TorqueQPSolver(), TorqueQPSolver(unconstrained_first=False)
    for _ in range(20):
        p = _random_qp(rng)
        a, b = first.solve(p), plain.solve(p)
        assert a.status == UNCONSTRAINED and a.iterations == 0
        assert b.status == "PROXQP_SOLVED"
        np.testing.assert_allclose(a.x, np.linalg.solve(p.H, -p.g), atol=1e-10)
        np.testing.assert_allclose(a.x, b.x, atol=1e-5)
    assert not first._qps  # proxsuite never ran


def test_an_active_constraint_goes_to_proxsuite_and_matches_goldfarb_idnani():
    quadprog = pytest.importorskip("quadprog")
    from controllers.wbc.qp import TorqueQPSolver

    rng = np.random.default_rng(4)
    for _ in range(20):
        p = _random_qp(rng, active=True)
        r = TorqueQPSolver().solve(p)
        assert r.status == "PROXQP_SOLVED"
        Cq = np.vstack([p.C, np.eye(12), -np.eye(12)]).T
        x_ref, *_, active_rows = quadprog.solve_qp(p.H, -p.g, Cq, np.concatenate([p.l, p.lb, -p.ub]), 0)
        assert 1 in active_rows  # the cut-off row binds at the exact optimum (quadprog counts from 1)
        np.testing.assert_allclose(r.x, x_ref, atol=5e-3)  # proxsuite stops on residuals: cold solves ~2e-3 here
        assert (p.C @ r.x >= p.l - 1e-6).all()


def test_the_unconstrained_step_refuses_an_indefinite_hessian_and_nan():
    from controllers.wbc.qp import unconstrained_minimiser

    rng = np.random.default_rng(5)
    p = _random_qp(rng)
    x = np.empty(12)
    assert unconstrained_minimiser(p.H, p.g, p.C, p.l, p.u, p.lb, p.ub, x)
    H = p.H.copy()
    H[3, 3] = -1.0
    assert not unconstrained_minimiser(H, p.g, p.C, p.l, p.u, p.lb, p.ub, x)
    g = p.g.copy()
    g[0] = np.nan
    assert not unconstrained_minimiser(p.H, g, p.C, p.l, p.u, p.lb, p.ub, x)
    assert not unconstrained_minimiser(p.H, p.g, p.C, p.l, p.u, p.lb, np.full(12, -100.0), x)  # ub < lb


def test_tick_like_sequences_with_shape_changes_and_shortcuts_solve_like_a_fresh_solver():
    """Consecutive problems drift slowly (as from tick to tick), switch between two shapes (four stance
    and one swing) and between a free and an active row: warm starts and skipped proxsuite calls must
    not change the answer."""
    quadprog = pytest.importorskip("quadprog")
    from controllers.wbc.qp import UNCONSTRAINED, TorqueQPSolver

    rng = np.random.default_rng(6)
    bases = {n: _random_qp(rng, n_in=n) for n in (15, 20)}
    solver = TorqueQPSolver()
    statuses = set()
    for tick in range(120):
        n = 20 if (tick // 15) % 2 == 0 else 15
        base = bases[n]
        g = base.g + 0.05 * np.sin(0.1 * tick + np.arange(12))
        l = base.l.copy()
        x_free = np.linalg.solve(base.H, -g)
        if (tick // 5) % 2:
            l[0] = base.C[0] @ x_free + 0.3  # the row cuts the free minimiser off every other five ticks
        p = dataclasses.replace(base, g=g, l=l)
        r = solver.solve(p)
        assert r.ok
        statuses.add(r.status)
        Cq = np.vstack([p.C, np.eye(12), -np.eye(12)]).T
        x_ref = quadprog.solve_qp(p.H, -p.g, Cq, np.concatenate([p.l, p.lb, -p.ub]), 0)[0]
        # proxsuite stops on residuals (1e-7): its cold solves are within ~2e-3 of the exact optimum here,
        # its warm ones within ~2e-5 (measured).
        np.testing.assert_allclose(r.x, x_ref, atol=5e-3)
    assert statuses == {UNCONSTRAINED, "PROXQP_SOLVED"}


def test_proxsuite_starts_cold_after_ticks_it_did_not_solve():
    """Between constrained problems solved by proxsuite lie problems solved by the unconstrained step;
    a warm start from proxsuite's stale result (multipliers of rows no longer active) answered "solved"
    4.5e-2 off the optimum on this sequence, a cold start 2.5e-3 (measured)."""
    quadprog = pytest.importorskip("quadprog")
    from controllers.wbc.qp import TorqueQPSolver

    worst = 0.0
    for seed in range(30):
        rng = np.random.default_rng(seed)
        base = _random_qp(rng)
        x_free = np.linalg.solve(base.H, -base.g)
        solver = TorqueQPSolver()
        for cut in ([0], [], [], [1], [], [0, 2], [], [3], [], [1, 3]):
            l = base.l.copy()
            l[cut] = base.C[cut] @ x_free + 0.5
            p = dataclasses.replace(base, l=l)
            r = solver.solve(p)
            Cq = np.vstack([p.C, np.eye(12), -np.eye(12)]).T
            x_ref = quadprog.solve_qp(p.H, -p.g, Cq, np.concatenate([p.l, p.lb, -p.ub]), 0)[0]
            worst = max(worst, float(np.abs(r.x - x_ref).max()))
    assert worst < 5e-3


def test_after_a_failed_qp_the_next_ones_get_the_lower_bound_until_one_is_solved():
    """A falling robot's QPs are infeasible: each spent the whole bound (1000 iterations for the trot, 75-270 ms).
    While the previous problem failed the bound is ``max_iter_after_failure``; a solved problem restores it."""
    from controllers.wbc.qp import TorqueQPSolver

    rng = np.random.default_rng(0)
    feasible = _random_qp(rng)
    l = feasible.l.copy()
    l[0] = 1e4  # C[0] x ≥ 1e4 cannot hold inside the ±50 N·m box
    infeasible = dataclasses.replace(feasible, l=l)
    solver = TorqueQPSolver(1000, 1e-7, max_iter_after_failure=20)
    first, second, third = (solver.solve(infeasible) for _ in range(3))
    assert first.x is None and second.x is None and third.x is None
    assert second.iterations == third.iterations < first.iterations / 20
    assert solver.solve(feasible).x is not None
    assert solver.solve(infeasible).iterations == first.iterations  # the full bound again
    plain = TorqueQPSolver(1000, 1e-7)  # None: the same bound throughout
    assert [plain.solve(infeasible).iterations for _ in range(2)] == [first.iterations] * 2


@pytest.mark.slow
def test_a_falling_exploring_trot_is_the_same_with_the_lowered_bound_after_a_failure(monkeypatch):
    """The trot's bound while its last QP failed (controllers.gaits.trot.TROT_QP_MAX_ITER_AFTER_FAILURE, 50) only cuts
    short infeasible QPs: an exploring velocity_extreme episode that falls and recovers from fallbacks on the way is
    bit-identical with the bound at 200."""
    import logging

    import gymnasium as gym

    import controllers.gaits.trot as trot
    import quad_env  # noqa: F401

    logging.getLogger("quad_env").setLevel(logging.ERROR)
    envs = []
    for bound in (trot.TROT_QP_MAX_ITER_AFTER_FAILURE, 200):
        monkeypatch.setattr(trot, "TROT_QP_MAX_ITER_AFTER_FAILURE", bound)
        envs.append(gym.make("quad_env/AnymalResidual-v0", gait="trot", task="velocity_extreme"))
    assert envs[0].unwrapped.controller.solver.max_iter_after_failure == 50
    assert envs[1].unwrapped.controller.solver.max_iter_after_failure == 200
    for e in envs:
        e.reset(seed=106)
    rng = np.random.default_rng(6)
    recoveries = failures = run = 0
    while True:
        a = rng.normal(0.0, 0.37, envs[0].action_space.shape).astype(np.float32).clip(-1.0, 1.0)
        (o0, r0, te0, tr0, i0), (o1, r1, te1, tr1, i1) = (e.step(a) for e in envs)
        assert np.array_equal(o0, o1) and r0 == r1 and (te0, tr0) == (te1, tr1)
        assert i0["qp_failures"] == i1["qp_failures"]
        failures += i0["qp_failures"]
        # A QP solved after fallbacks ends their run: the run is then shorter than the last one plus this step's.
        recoveries += run > 0 and i0["consecutive_qp_failures"] < run + i0["qp_failures"]
        run = i0["consecutive_qp_failures"]
        if te0 or tr0:
            break
    assert te0 and failures > 40 and recoveries >= 1  # it fell, and QPs were solved right after fallbacks


def _pyramid_violation_N(out, mu):
    """Largest amount [N] by which a stance foot's predicted force leaves its friction pyramid (0 inside)."""
    worst = 0.0
    for i, in_stance in enumerate(out.stance):
        if in_stance:
            worst = max(worst, float(-(contact_rows(UP[i], mu)[:4] @ out.contact_forces[i]).min()))
    return worst


def test_a_failed_qp_falls_back_to_torques_that_keep_every_contact_inside_its_pyramid(robot):
    """μ = 0.02 makes the hard form (36) infeasible: no torque tracks the 4 cm offset exactly inside the pyramids.
    The least-violation fallback drops exactness, not physics; the motion-space torque of (24) drops physics."""
    state = _standing_state(robot)
    ref = _reference(robot, state, offset=(0.04, 0.0, 0.0))
    soft = _controller(robot, mu=0.02, form="hard", fallback="least_violation").compute(state, ref)
    assert soft.qp_failed and soft.status.endswith(":LEAST_VIOLATION"), soft.status
    assert _pyramid_violation_N(soft, 0.02) < 1e-3
    assert np.all(soft.contact_forces[:, 2] >= 10.0 - 1e-3) and np.all(np.abs(soft.tau) <= 40.0 + 1e-9)
    clipped = _controller(robot, mu=0.02, form="hard").compute(state, ref)  # the default
    assert clipped.qp_failed and clipped.status == "FALLBACK:PROXQP_PRIMAL_INFEASIBLE"
    assert _pyramid_violation_N(clipped, 0.02) > 5.0


def test_the_least_violation_problem_solves_a_feasible_qp_to_its_own_solution():
    from controllers.wbc.qp import QPProblem, TorqueQPSolver, soft_problem

    rng = np.random.default_rng(3)
    B = rng.normal(size=(12, 12))
    H = B @ B.T + np.eye(12)
    g = rng.normal(size=12) * 10
    C = rng.normal(size=(8, 12))
    p = QPProblem(H=H, g=g, A=None, b=None, C=C, l=np.full(8, -1.0), u=np.full(8, 1.0), lb=np.full(12, -2.0),
                  ub=np.full(12, 2.0))
    exact = TorqueQPSolver(max_iter=1000).solve(p)
    assert exact.ok and p.violation(exact.x) < 1e-6
    assert np.max(np.abs(C @ exact.x)) > 1.0 - 1e-6  # a row is active: the slack's weight matters
    soft = TorqueQPSolver().solve_least_violation(p)
    assert soft.ok and soft.violation < 1e-3 and np.allclose(soft.x, exact.x, atol=1e-3)
    assert soft_problem(p).H.shape == (20, 20)
    infeasible = QPProblem(H=H, g=g, A=None, b=None, C=np.eye(12)[:1], l=np.array([3.0]), u=np.array([4.0]),
                           lb=np.full(12, -2.0), ub=np.full(12, 2.0))  # x0 ≥ 3 but |x0| ≤ 2
    assert not TorqueQPSolver().solve(infeasible).ok
    least = TorqueQPSolver().solve_least_violation(infeasible)
    assert least.ok and least.x[0] == pytest.approx(2.0, abs=1e-5) and least.violation == pytest.approx(1.0, abs=1e-5)


def test_an_unknown_qp_fallback_is_refused_by_name():
    with pytest.raises(ValueError, match="fallback.*'nope'"):
        QPConfig(fallback="nope")
