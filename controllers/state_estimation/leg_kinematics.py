"""The legs as a sensor: each foot in the base frame from the joint angles, its Jacobian, and the contact force the
joint torques imply.

With the base at the origin (identity pose), Pinocchio's world frame is the base frame B, so the foot sphere centre's
position is s_i(q_j) (B) and its LOCAL_WORLD_ALIGNED Jacobian's joint columns are ∂s_i/∂q_j. The encoders' noise
Σ_q (diagonal) gives the kinematics' covariance Σ_s = J Σ_q Jᵀ (eq. E4's n_s).

A stance leg's joint torques hold the ground's force f_i on its foot: τ_leg = g_leg(q) − J_legᵀ f_i − (leg inertia and
Coriolis terms, neglected: the legs are light) ⇒ f_i = −J_leg⁻ᵀ (τ_leg − g_leg) in B (:meth:`LegKinematics.foot_forces`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controllers.dynamics.model import RobotModel


class LegKinematics:
    """Feet in the base frame for ``robot`` (the project's leg order, sphere centres)."""

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.create_data()
        self._frames = [robot.foot_center_frame_ids[leg] for leg in robot.legs]
        n = self.model.nv - 6
        if n != 3 * len(self._frames):
            raise ValueError(f"LegKinematics needs 3 joints per leg, got {n} joints for {len(self._frames)} legs")
        self._q = np.array(pin.neutral(self.model))
        self._q[:7] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        self.feet_b = np.zeros((len(self._frames), 3))
        self.rotations_b = np.zeros((len(self._frames), 3, 3))
        """Each foot frame's (the shank's) orientation in B, from the latest :meth:`update`."""
        self.jacobians = np.zeros((len(self._frames), 3, 3))
        """Each leg's 3 × 3 ∂s_i/∂(its joints), from the latest :meth:`update`."""

    def update(self, joint_positions: np.ndarray) -> np.ndarray:
        """The feet in B (4 × 3) [m] at ``joint_positions`` [rad] (the project's joint order); keeps their Jacobians."""
        q = self._q
        q[7:] = joint_positions
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for i, frame in enumerate(self._frames):
            placement = data.oMf[frame]
            self.feet_b[i] = placement.translation
            self.rotations_b[i] = placement.rotation
            J = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            self.jacobians[i] = J[:3, 6 + 3 * i:9 + 3 * i]
        return self.feet_b.copy()

    def covariances(self, encoder_sigma_rad: float) -> np.ndarray:
        """Σ_s = J Σ_q Jᵀ per foot (4 × 3 × 3) [m²] for encoder noise ``encoder_sigma_rad`` on every joint."""
        return encoder_sigma_rad ** 2 * np.einsum("lij,lkj->lik", self.jacobians, self.jacobians)

    def foot_forces(self, joint_torques: np.ndarray) -> np.ndarray:
        """f_i = −J_leg⁻ᵀ (τ_leg − g_leg(q)) (4 × 3, B) [N]: the ground's force on each foot that the joint torques
        ``joint_torques`` [N·m] hold against the leg's gravity g_leg, with the base level (the module docstring), at
        the joint angles of the latest :meth:`update`."""
        g = pin.computeGeneralizedGravity(self.model, self.data, self._q)[6:]
        tau = (np.asarray(joint_torques, dtype=float) - g).reshape(len(self._frames), 3, 1)
        JT = np.transpose(self.jacobians, (0, 2, 1))
        try:
            return -np.linalg.solve(JT, tau)[:, :, 0]
        except np.linalg.LinAlgError:  # a straight (singular) leg: the least-squares forces
            return -np.stack([np.linalg.lstsq(J, t[:, 0], rcond=None)[0] for J, t in zip(JT, tau, strict=True)])
