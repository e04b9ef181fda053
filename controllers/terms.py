"""Dynamics and kinematics terms, computed once per control tick with Pinocchio (paper-math §3 step 1).

Conventions: generalised velocity ``v`` is Pinocchio's (base twist in the base frame, then joints);
every Jacobian maps ``v`` to world-aligned quantities (``LOCAL_WORLD_ALIGNED``), and every drift is the
classical acceleration ``J̇ v`` of the point or frame at ``v̇ = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from controllers.legs import LEGS
from controllers.robot import RobotModel
from controllers.state import RobotState

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def skew(x: np.ndarray) -> np.ndarray:
    """[x]× such that ``skew(x) @ y == np.cross(x, y)``."""
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


@dataclass(frozen=True)
class RobotTerms:
    """Everything a controller reads about the robot at one tick (read-only by convention).

    Attributes:
        M: joint-space inertia (18×18, symmetric) [kg, kg·m, kg·m²].
        h: Coriolis, centrifugal and gravity terms (18) [N, N·m].
        foot_pos: contact point of each foot, the bottom of its sphere along the terrain normal (4×3) [m].
        foot_jac: no-slip Jacobian of each contact point (4×3×18): velocity of the sphere's material
            point at the contact, ``J_s,lin − [d]× J_s,ang`` [m/s per unit of v].
        foot_drift: ``J̇ v`` of that constraint (4×3) [m/s²].
        foot_pos_jac: Jacobian of the contact point's *position* ``s + d`` (4×3×18): the swing task's
            Jacobian, which equals the sphere centre's linear Jacobian.
        foot_pos_drift: its drift (4×3) [m/s²].
        base_pos: base origin in world (3) [m].
        base_rot: base rotation, base → world (3×3).
        base_jac: torso Jacobian (6×18): base-origin linear velocity and angular velocity, world axes.
        base_drift: ``J̇b v`` (6) [m/s², rad/s²].
        base_twist: world-aligned (linear, angular) base velocity (6) [m/s, rad/s].
        com: centre of mass in world (3) [m].
        mass: total mass of the model [kg].
    """

    M: np.ndarray
    h: np.ndarray
    foot_pos: np.ndarray
    foot_jac: np.ndarray
    foot_drift: np.ndarray
    foot_pos_jac: np.ndarray
    foot_pos_drift: np.ndarray
    base_pos: np.ndarray
    base_rot: np.ndarray
    base_jac: np.ndarray
    base_drift: np.ndarray
    base_twist: np.ndarray
    com: np.ndarray
    mass: float


def compute_terms(robot: RobotModel, data: pin.Data, state: RobotState, normals: np.ndarray) -> RobotTerms:
    """Compute :class:`RobotTerms` at ``state``.

    Args:
        robot: the Pinocchio model with its frame ids.
        data: a ``pin.Data`` of ``robot.model`` (overwritten).
        state: configuration and velocity.
        normals: terrain normal under each foot, world frame (4×3) [unit vectors].

    The contact point of foot i is ``c = s − r n`` (s the sphere centre, r its radius, n fixed in
    world). A rolling contact forbids slip of the sphere's material point at c:
    ``v_s + ω × d = 0`` with ``d = −r n``, so the constraint Jacobian is ``J_c = J_s,lin − [d]× J_s,ang``
    and, since d is constant in world, its drift is ``J̇_c v = a_s + α × d`` at ``v̇ = 0``
    (paper-math §9, trap 2). The position of c itself moves with the centre: ``ċ = J_s,lin v``.
    """
    model = robot.model
    q, v = state.q, state.v
    pin.computeAllTerms(model, data, q, v)
    # Drift accelerations: kinematics with v̇ = 0 (computeAllTerms leaves data.a undefined).
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    M = np.triu(data.M) + np.triu(data.M, 1).T
    h = data.nle.copy()

    foot_pos = np.empty((4, 3))
    foot_jac = np.empty((4, 3, model.nv))
    foot_drift = np.empty((4, 3))
    foot_pos_jac = np.empty((4, 3, model.nv))
    foot_pos_drift = np.empty((4, 3))
    r = robot.foot_radius
    for i, leg in enumerate(LEGS):
        fid = robot.foot_center_frame_ids[leg]
        J6 = pin.getFrameJacobian(model, data, fid, LWA)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, LWA)
        d = -r * normals[i]
        foot_pos[i] = data.oMf[fid].translation + d
        foot_jac[i] = J6[:3] - skew(d) @ J6[3:]
        foot_drift[i] = acc.linear + np.cross(acc.angular, d)
        foot_pos_jac[i] = J6[:3]
        foot_pos_drift[i] = acc.linear

    bid = robot.base_frame_id
    base_jac = pin.getFrameJacobian(model, data, bid, LWA)
    acc_b = pin.getFrameClassicalAcceleration(model, data, bid, LWA)
    return RobotTerms(
        M=M,
        h=h,
        foot_pos=foot_pos,
        foot_jac=foot_jac,
        foot_drift=foot_drift,
        foot_pos_jac=foot_pos_jac,
        foot_pos_drift=foot_pos_drift,
        base_pos=data.oMf[bid].translation.copy(),
        base_rot=data.oMf[bid].rotation.copy(),
        base_jac=base_jac,
        base_drift=np.r_[acc_b.linear, acc_b.angular],
        base_twist=base_jac @ v,
        com=data.com[0].copy(),
        mass=robot.mass,
    )
