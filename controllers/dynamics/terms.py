"""Dynamics and kinematics terms, computed once per control tick (docs/equations.md §3 step 1).

:func:`compute_terms` evaluates them in one compiled call (``controllers.dynamics.tree_dynamics``, built from the
Pinocchio model); :func:`compute_terms_pinocchio` computes the same with Pinocchio's algorithms and is
the reference the tests hold it to.

Conventions: generalised velocity ``v`` is Pinocchio's (base twist in the base frame, then joints);
every Jacobian maps ``v`` to world-aligned quantities (``LOCAL_WORLD_ALIGNED``), and every drift is the
classical acceleration ``J̇ v`` of the point or frame at ``v̇ = 0``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit

from controllers.dynamics.model import RobotModel
from controllers.dynamics.tree_dynamics import tree_terms
from controllers.state import RobotState

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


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


_ZERO_V = np.zeros(18)
@njit(cache=True)
def _symmetrize_upper(M):
    """Full symmetric matrix from the upper triangle that CRBA fills."""
    n = M.shape[0]
    out = M.copy()
    for i in range(n):
        for j in range(i):
            out[i, j] = M[j, i]
    return out


@njit(cache=True)
def _contact_point_terms(J6, acc, centre, radius, normals):
    """Contact-point Jacobians ``J_lin − [d]× J_ang``, drifts ``a + α × d`` and positions ``s + d``
    (d = −r n) of the feet (one per row of ``normals``) from their sphere-centre Jacobians and classical
    accelerations."""
    nv = J6.shape[2]
    nf = normals.shape[0]
    jac = np.empty((nf, 3, nv))
    drift = np.empty((nf, 3))
    pos = np.empty((nf, 3))
    for i in range(nf):
        d0 = -radius * normals[i, 0]
        d1 = -radius * normals[i, 1]
        d2 = -radius * normals[i, 2]
        for c in range(nv):
            wx, wy, wz = J6[i, 3, c], J6[i, 4, c], J6[i, 5, c]
            # −[d]× w = w × d
            jac[i, 0, c] = J6[i, 0, c] + (wy * d2 - wz * d1)
            jac[i, 1, c] = J6[i, 1, c] + (wz * d0 - wx * d2)
            jac[i, 2, c] = J6[i, 2, c] + (wx * d1 - wy * d0)
        ax, ay, az = acc[i, 3], acc[i, 4], acc[i, 5]
        drift[i, 0] = acc[i, 0] + (ay * d2 - az * d1)
        drift[i, 1] = acc[i, 1] + (az * d0 - ax * d2)
        drift[i, 2] = acc[i, 2] + (ax * d1 - ay * d0)
        pos[i, 0] = centre[i, 0] + d0
        pos[i, 1] = centre[i, 1] + d1
        pos[i, 2] = centre[i, 2] + d2
    return jac, drift, pos


@njit(cache=True)
def _compiled_terms(q, v, radius, normals, parents, kinds, idx_q, idx_v, axes, placement_R, placement_p, mass, com,
                    inertia, ancestor, gravity, frame_joint, frame_R, frame_p):
    M, h, pos, rot, J6, acc = tree_terms(q, v, parents, kinds, idx_q, idx_v, axes, placement_R, placement_p, mass,
                                         com, inertia, ancestor, gravity, frame_joint, frame_R, frame_p)
    foot_jac, foot_drift, foot_pos = _contact_point_terms(J6, acc, pos, radius, normals)
    base_jac = np.ascontiguousarray(J6[4])
    return (M, h, foot_pos, foot_jac, foot_drift, np.ascontiguousarray(J6[:4, :3]), np.ascontiguousarray(acc[:4, :3]),
            pos[4].copy(), rot[4].copy(), base_jac, acc[4].copy(), base_jac @ v)


@njit(cache=True)
def _compiled_terms_into(q, v, radius, normals, parents, kinds, idx_q, idx_v, axes, placement_R, placement_p, mass,
                         com, inertia, ancestor, gravity, frame_joint, frame_R, frame_p, M, h, foot_pos, foot_jac,
                         foot_drift, foot_pos_jac, foot_pos_drift, base_pos, base_rot, base_jac, base_drift, base_twist):
    out = _compiled_terms(q, v, radius, normals, parents, kinds, idx_q, idx_v, axes, placement_R, placement_p, mass,
                          com, inertia, ancestor, gravity, frame_joint, frame_R, frame_p)
    M[:] = out[0]
    h[:] = out[1]
    foot_pos[:] = out[2]
    foot_jac[:] = out[3]
    foot_drift[:] = out[4]
    foot_pos_jac[:] = out[5]
    foot_pos_drift[:] = out[6]
    base_pos[:] = out[7]
    base_rot[:] = out[8]
    base_jac[:] = out[9]
    base_drift[:] = out[10]
    base_twist[:] = out[11]


def empty_terms(nv: int = 18) -> RobotTerms:
    """A :class:`RobotTerms` of uninitialised arrays, to be filled by :func:`terms_filler`'s ``fill``."""
    return RobotTerms(M=np.empty((nv, nv)), h=np.empty(nv), foot_pos=np.empty((4, 3)), foot_jac=np.empty((4, 3, nv)),
                      foot_drift=np.empty((4, 3)), foot_pos_jac=np.empty((4, 3, nv)), foot_pos_drift=np.empty((4, 3)),
                      base_pos=np.empty(3), base_rot=np.empty((3, 3)), base_jac=np.empty((6, nv)),
                      base_drift=np.empty(6), base_twist=np.empty(6))


def terms_filler(robot: RobotModel, out: RobotTerms) -> Callable[[np.ndarray, np.ndarray, np.ndarray], RobotTerms]:
    """``fill(q, v, normals)``: :func:`compute_terms` of ``robot`` written into the arrays of ``out`` at configuration q
    and velocity v
    (RobotState's conventions) on the terrain ``normals`` (4×3), returning ``out``, with the robot's tree arrays and
    ``out``'s arrays bound once (a controller's per-tick call, without 27 attribute reads a tick)."""
    radius, tree = robot.foot_radius, robot.tree.arrays()
    outs = (out.M, out.h, out.foot_pos, out.foot_jac, out.foot_drift, out.foot_pos_jac, out.foot_pos_drift, out.base_pos,
            out.base_rot, out.base_jac, out.base_drift, out.base_twist)

    def fill(q: np.ndarray, v: np.ndarray, normals: np.ndarray) -> RobotTerms:
        _compiled_terms_into(q, v, radius, normals, *tree, *outs)
        return out

    return fill


def compute_terms(robot: RobotModel, state: RobotState, normals: np.ndarray) -> RobotTerms:
    """Compute :class:`RobotTerms` at ``state`` in one compiled call (same definitions as
    :func:`compute_terms_pinocchio`, which the tests compare it with)."""
    return RobotTerms(*_compiled_terms(state.q, state.v, robot.foot_radius, normals, *robot.tree.arrays()))


def compute_terms_pinocchio(robot: RobotModel, data: pin.Data, state: RobotState, normals: np.ndarray) -> RobotTerms:
    """Compute :class:`RobotTerms` at ``state`` with Pinocchio's algorithms (the reference).

    Args:
        robot: the Pinocchio model with its frame ids.
        data: a ``pin.Data`` of ``robot.model`` (overwritten).
        state: configuration and velocity.
        normals: terrain normal under each foot, world frame (4×3) [unit vectors].

    The contact point of foot i is ``c = s − r n`` (s the sphere centre, r its radius, n fixed in
    world). A rolling contact forbids slip of the sphere's material point at c:
    ``v_s + ω × d = 0`` with ``d = −r n``, so the constraint Jacobian is ``J_c = J_s,lin − [d]× J_s,ang``
    and, since d is constant in world, its drift is ``J̇_c v = a_s + α × d`` at ``v̇ = 0``
    (docs/equations.md §9, trap 2). The position of c itself moves with the centre: ``ċ = J_s,lin v``.
    """
    model = robot.model
    q, v = state.q, state.v
    pin.computeAllTerms(model, data, q, v)
    # Drift accelerations: kinematics with v̇ = 0 (computeAllTerms leaves data.a undefined).
    pin.forwardKinematics(model, data, q, v, _ZERO_V)
    M = _symmetrize_upper(data.M)
    h = data.nle.copy()

    J6 = np.empty((5, 6, model.nv))
    acc = np.empty((5, 6))
    pos = np.empty((4, 3))
    for j, fid in enumerate(robot.task_frame_ids[:4]):
        pos[j] = pin.updateFramePlacement(model, data, fid).translation
        J6[j] = pin.getFrameJacobian(model, data, fid, LWA)
        acc[j] = pin.getFrameClassicalAcceleration(model, data, fid, LWA).vector
    # The base frame is the free-flyer joint frame: its pose is q itself.
    bid = robot.base_frame_id
    J6[4] = pin.getFrameJacobian(model, data, bid, LWA)
    acc[4] = pin.getFrameClassicalAcceleration(model, data, bid, LWA).vector
    base_rot = data.oMi[1].rotation.copy()
    foot_jac, foot_drift, foot_pos = _contact_point_terms(J6, acc, pos, robot.foot_radius, normals)
    base_jac = J6[4]
    return RobotTerms(
        M=M,
        h=h,
        foot_pos=foot_pos,
        foot_jac=foot_jac,
        foot_drift=foot_drift,
        foot_pos_jac=J6[:4, :3],
        foot_pos_drift=acc[:4, :3],
        base_pos=np.array(q[:3]),
        base_rot=base_rot,
        base_jac=base_jac,
        base_drift=acc[4],
        base_twist=base_jac @ v,
    )
