"""The only place where MuJoCo and Pinocchio conventions meet.

=================  ====================================  ====================================
quantity           MuJoCo (``qpos``, ``qvel``, ``ctrl``)   Pinocchio / controllers
=================  ====================================  ====================================
base quaternion    (w, x, y, z)                          (x, y, z, w)
base linear vel.   world frame                           base (local) frame
base angular vel.  base (local) frame                    base (local) frame
joint order        LF, RF, LH, RH (URDF order)           LF, LH, RF, RH (``controllers.robots.legs``)
=================  ====================================  ====================================

With R the base rotation (base → world), ``v_pin = T v_mj`` with ``T = blockdiag(Rᵀ, I3, Π)``, Π the
joint permutation, and hence ``M_mj = Tᵀ M_pin T`` and ``J_mj = J_pin T`` for world-frame point
Jacobians. Accelerations pick up the derivative of T: the base linear part is
``a_pin = Rᵀ a_mj - ω_b × (Rᵀ v_mj)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numba import njit

from controllers.dynamics.checks import all_finite_nb
from controllers.robots.legs import JOINT_NAMES
from controllers.state import RobotState


def quat_wxyz_to_xyzw(quat: np.ndarray) -> np.ndarray:
    """Reorder a quaternion from MuJoCo's (w, x, y, z) to Pinocchio's (x, y, z, w)."""
    return np.array([quat[1], quat[2], quat[3], quat[0]])


def quat_xyzw_to_wxyz(quat: np.ndarray) -> np.ndarray:
    """Reorder a quaternion from Pinocchio's (x, y, z, w) to MuJoCo's (w, x, y, z)."""
    return np.array([quat[3], quat[0], quat[1], quat[2]])


@njit(cache=True)
def rotation_from_wxyz(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix (body → world) of the quaternion (w, x, y, z) (4, float64), normalised first."""
    n = np.sqrt(quat[0] ** 2 + quat[1] ** 2 + quat[2] ** 2 + quat[3] ** 2)
    w, x, y, z = quat[0] / n, quat[1] / n, quat[2] / n, quat[3] / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


@njit(cache=True)
def _q_to_pin(qpos, joint_perm):
    q = np.empty(qpos.shape[0])
    q[:3] = qpos[:3]
    q[3], q[4], q[5], q[6] = qpos[4], qpos[5], qpos[6], qpos[3]
    for i in range(joint_perm.shape[0]):
        q[7 + i] = qpos[7 + joint_perm[i]]
    return q


@njit(cache=True)
def _v_to_pin(qpos, qvel, joint_perm):
    """v[:3] = Rᵀ v_world (R of the normalised quaternion), the rest reordered."""
    R = rotation_from_wxyz(qpos[3:7])
    v = np.empty(qvel.shape[0])
    for r in range(3):
        v[r] = R[0, r] * qvel[0] + R[1, r] * qvel[1] + R[2, r] * qvel[2]
    v[3:6] = qvel[3:6]
    for i in range(joint_perm.shape[0]):
        v[6 + i] = qvel[6 + joint_perm[i]]
    return v


@njit(cache=True)
def state_to_pin(qpos, qvel, joint_perm):
    """(q, v) of :func:`_q_to_pin` and :func:`_v_to_pin` and whether every entry of both is finite, in one call (the
    env's per-tick conversion)."""
    q = _q_to_pin(qpos, joint_perm)
    v = _v_to_pin(qpos, qvel, joint_perm)
    return q, v, all_finite_nb((q, v))


@dataclass(frozen=True)
class EngineMap:
    """Index maps between one compiled MuJoCo model and the controller's conventions.

    Attributes:
        joint_perm: ``joint_perm[i]`` is the MuJoCo joint slot (0..11 after the free joint) of the
            controller's joint ``i``.
        actuator_perm: ``actuator_perm[i]`` is the MuJoCo actuator driving the controller's joint ``i``.
    """

    joint_perm: np.ndarray
    actuator_perm: np.ndarray

    @staticmethod
    def from_model(model: mujoco.MjModel, joint_names: tuple[str, ...] = JOINT_NAMES) -> EngineMap:
        """Build the maps from joint and actuator names (``joint_names`` in the controller's order, the robot
        spec's); raises ``ValueError`` if a joint is missing."""
        n = len(joint_names)
        if model.nq != 7 + n or model.nv != 6 + n or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"expected a free-floating {n}-joint robot (nq={7 + n}, nv={6 + n}), got nq={model.nq}, "
                             f"nv={model.nv}")
        slots = {}
        for j in range(1, model.njnt):
            slots[model.joint(j).name] = model.jnt_dofadr[j] - 6
        acts = {model.actuator(a).name: a for a in range(model.nu)}
        missing = [name for name in joint_names if name not in slots or name not in acts]
        if missing:
            raise ValueError(f"MuJoCo model lacks joints/actuators {missing}")
        joint_perm = np.array([slots[name] for name in joint_names])
        actuator_perm = np.array([acts[name] for name in joint_names])
        joint_perm.setflags(write=False)
        actuator_perm.setflags(write=False)
        return EngineMap(joint_perm=joint_perm, actuator_perm=actuator_perm)

    # --- configuration -------------------------------------------------------------------------
    def q_to_pin(self, qpos: np.ndarray) -> np.ndarray:
        """MuJoCo ``qpos`` (nq) → Pinocchio ``q`` (nq)."""
        return _q_to_pin(np.asarray(qpos, dtype=float), self.joint_perm)

    def q_to_mj(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio ``q`` (nq) → MuJoCo ``qpos`` (nq)."""
        qpos = np.empty(7 + self.joint_perm.shape[0])
        qpos[:3] = q[:3]
        qpos[3:7] = quat_xyzw_to_wxyz(q[3:7])
        qpos[7:][self.joint_perm] = q[7:]
        return qpos

    # --- velocity ------------------------------------------------------------------------------
    def velocity_transform(self, qpos: np.ndarray) -> np.ndarray:
        """T (nv×nv) with ``v_pin = T v_mj`` at configuration ``qpos``."""
        nj = self.joint_perm.shape[0]
        T = np.zeros((6 + nj, 6 + nj))
        T[:3, :3] = rotation_from_wxyz(qpos[3:7]).T
        T[3:6, 3:6] = np.eye(3)
        T[6 + np.arange(nj), 6 + self.joint_perm] = 1.0
        return T

    def v_to_pin(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """MuJoCo ``qvel`` (nv) → Pinocchio ``v`` (nv) at configuration ``qpos``."""
        return _v_to_pin(np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float), self.joint_perm)

    def v_to_mj(self, qpos: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Pinocchio ``v`` (nv) → MuJoCo ``qvel`` (nv) at configuration ``qpos``."""
        qvel = np.empty(6 + self.joint_perm.shape[0])
        qvel[:3] = rotation_from_wxyz(qpos[3:7]) @ v[:3]
        qvel[3:6] = v[3:6]
        qvel[6:][self.joint_perm] = v[6:]
        return qvel

    def a_to_pin(self, qpos: np.ndarray, qvel: np.ndarray, qacc: np.ndarray) -> np.ndarray:
        """MuJoCo ``qacc`` → Pinocchio ``a`` (the time derivative of ``v_pin``)."""
        R = rotation_from_wxyz(qpos[3:7])
        a = np.empty(6 + self.joint_perm.shape[0])
        a[:3] = R.T @ qacc[:3] - np.cross(qvel[3:6], R.T @ qvel[:3])
        a[3:6] = qacc[3:6]
        a[6:] = qacc[6:][self.joint_perm]
        return a

    # --- actuation -----------------------------------------------------------------------------
    def torques_to_ctrl(self, tau: np.ndarray) -> np.ndarray:
        """Joint torques (controller order) [N·m] → MuJoCo ``ctrl`` (actuator order)."""
        ctrl = np.empty(self.actuator_perm.shape[0])
        self.torques_into_ctrl(tau, ctrl)
        return ctrl

    def torques_into_ctrl(self, tau: np.ndarray, ctrl: np.ndarray) -> None:
        """Write joint torques (controller order) [N·m] into MuJoCo's ``ctrl`` (actuator order)."""
        ctrl[self.actuator_perm] = tau

    def ctrl_to_torques(self, ctrl: np.ndarray) -> np.ndarray:
        """MuJoCo ``ctrl`` → joint torques in the controller's order."""
        return np.asarray(ctrl)[self.actuator_perm].copy()

    def robot_state(self, data: mujoco.MjData) -> RobotState:
        """The controller's :class:`RobotState` of ``data`` (a copy; read-only arrays)."""
        return self.state_of(data.qpos, data.qvel, data.time)

    def state_of(self, qpos: np.ndarray, qvel: np.ndarray, t: float) -> RobotState:
        """The controller's :class:`RobotState` of MuJoCo's ``qpos``, ``qvel`` at time ``t`` [s] (new read-only arrays;
        NaN/inf refused): the conversion of every tick."""
        q, v, finite = state_to_pin(qpos, qvel, self.joint_perm)
        return RobotState.trusted(q, v, t, finite)
