"""The compiled rigid-body terms are Pinocchio's terms: same M, h, frames, Jacobians and drifts."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controllers.dynamics.terms import compute_terms, compute_terms_pinocchio
from controllers.dynamics.tree_dynamics import tree_parameters
from controllers.state import RobotState
from tests.conftest import random_configuration

SEEDS = range(10)
FIELDS = ("M", "h", "foot_pos", "foot_jac", "foot_drift", "foot_pos_jac", "foot_pos_drift", "base_pos", "base_rot",
          "base_jac", "base_drift", "base_twist")


def _random_state(robot, seed: int) -> tuple[RobotState, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = random_configuration(robot.model, rng)
    v = rng.normal(0.0, 2.0, 18)
    normals = rng.normal(size=(4, 3)) + np.array([0.0, 0.0, 3.0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return RobotState(q=q, v=v, t=0.0), normals


@pytest.mark.parametrize("seed", SEEDS)
def test_compiled_terms_equal_pinocchios_at_random_states(robot, seed):
    state, normals = _random_state(robot, seed)
    fast = compute_terms(robot, state, normals)
    ref = compute_terms_pinocchio(robot, robot.create_data(), state, normals)
    for name in FIELDS:
        a, b = getattr(fast, name), getattr(ref, name)
        scale = max(1.0, float(np.abs(b).max()))
        assert a.shape == b.shape, name
        assert np.abs(a - b).max() <= 1e-11 * scale, f"{name}: {np.abs(a - b).max():.3e}"


def test_compiled_mass_matrix_is_symmetric_positive_definite(robot):
    state, normals = _random_state(robot, 0)
    M = compute_terms(robot, state, normals).M
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0


def test_compiled_bias_is_gravity_alone_at_rest(robot):
    # h(q, 0) = g(q): Pinocchio's computeGeneralizedGravity, an independent algorithm.
    state, normals = _random_state(robot, 3)
    rest = RobotState(q=state.q, v=np.zeros(18), t=0.0)
    g = pin.computeGeneralizedGravity(robot.model, robot.create_data(), state.q)
    assert np.allclose(compute_terms(robot, rest, normals).h, g, atol=1e-10)
    # Base rows: the whole weight, m·g along world z, expressed in the base frame.
    R = pin.Quaternion(state.q[3:7]).toRotationMatrix()
    assert np.allclose(g[:3], R.T @ np.array([0.0, 0.0, robot.mass * 9.81]), atol=1e-9)


def test_kinetic_energy_of_the_compiled_mass_matrix_matches_pinocchio(robot):
    state, normals = _random_state(robot, 5)
    M = compute_terms(robot, state, normals).M
    T = pin.computeKineticEnergy(robot.model, robot.create_data(), state.q, state.v)
    assert 0.5 * state.v @ M @ state.v == pytest.approx(T, rel=1e-12)


def test_tree_extraction_rejects_joints_it_cannot_evaluate():
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(ValueError, match="JointModelSpherical"):
        tree_parameters(model, ())
