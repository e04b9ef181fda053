"""How far a leg reaches, and the highest torso that keeps every foothold within that reach (terrain trot).

A leg's *shoulder* is its flexion joint (the second of :attr:`~controllers.robots.spec.RobotSpec.joints_per_leg`,
HFE on ANYmal), which the first joint (HAA) moves only about the torso's x axis. Its *reach* is
:data:`REACH_SHARE` of the distance from the shoulder to the foot's contact point with the knee straight (the last
joint at 0), measured at the nominal posture. A foot farther than that stands on a nearly straight knee: the leg's
Jacobian is close to singular, so the joint torque needed for a force across the leg grows without bound.

The torso keeps every support within reach by coming down and pitching (:func:`reach_correction`): a front
leg out of reach lowers the front shoulders, a hind one the hind shoulders, and the other pair keeps its height.
Lowering the whole torso instead put the hind thighs on the nosing behind them going down 10 cm stairs at 0.5 m/s
(the front legs reaching down the flight lowered the torso 5.5 cm; seeds 0-9 fell, 0 of 10 before; measured).

Why it matters: on 15 cm stairs (30 cm treads) the trot's torso stood at the mean of its four supports plus the
standing height, pitched along the stairs. A trailing hind foot at the back of its tread stood 15 cm below the
stairs' slope line, so its leg went straight (ANYmal B, LH knee at −0.07 rad, 0.59 m from its shoulder against
0.488 standing): every joint saturated at 40 N·m, the QP failed and the trot fell (seed 0 up, 6.1 s; measured).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from controllers.dynamics.model import RobotModel

REACH_SHARE = 0.9
"""A leg's reach as a share of its straight-knee distance from shoulder to foot contact (ANYmal B: 0.9 × 0.590 m =
0.531 m, standing 0.488 m; ANYmal C: 0.9 × 0.643 = 0.578 m, standing 0.531 m)."""


def leg_reach(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """Each leg's shoulder in the base frame at the nominal posture (legs × 3) [m] and its reach (legs) [m]
    (the module docstring), in the robot's leg order."""
    model, data = robot.model, robot.create_data()
    spec = robot.spec
    q = np.array(robot.nominal_q, dtype=float)
    shoulders = np.empty((len(robot.legs), 3))
    reach = np.empty(len(robot.legs))
    for i, leg in enumerate(robot.legs):
        shoulder_joint = model.getJointId(f"{leg}_{spec.joints_per_leg[1]}")
        knee_joint = model.getJointId(f"{leg}_{spec.joints_per_leg[-1]}")
        if shoulder_joint >= model.njoints or knee_joint >= model.njoints:
            raise ValueError(f"robot {spec.name!r}: leg {leg} has no joint {leg}_{spec.joints_per_leg[1]} or "
                             f"{leg}_{spec.joints_per_leg[-1]} in its URDF")
        pin.framesForwardKinematics(model, data, q)
        base = data.oMi[1]  # the floating base
        shoulders[i] = base.actInv(data.oMi[shoulder_joint].translation)
        straight = q.copy()
        straight[model.joints[knee_joint].idx_q] = 0.0
        pin.framesForwardKinematics(model, data, straight)  # the knee alone moved: base and shoulder stay
        foot = base.actInv(data.oMf[robot.foot_center_frame_ids[leg]].translation) - [0.0, 0.0, robot.foot_radius]
        reach[i] = REACH_SHARE * float(np.linalg.norm(foot - shoulders[i]))
    return shoulders, reach


def reach_caps(positions: np.ndarray, R: np.ndarray, supports: np.ndarray, shoulders: np.ndarray,
               reach: np.ndarray) -> np.ndarray:
    """Per leg, the highest torso height [m] at which, with the torso at ``positions[i]``'s horizontal position
    (legs × 3, world: where the torso stands when that support bears load, at a swing's touchdown) and attitude ``R``
    (world), leg i's shoulder (``shoulders``, base frame) is within its ``reach`` [m] of its support point
    (``supports``, world contact points: stance feet and swing footholds). +inf for a support farther than the reach
    horizontally (no height brings it closer)."""
    caps = np.full(supports.shape[0], math.inf)
    for i in range(supports.shape[0]):
        s = R @ shoulders[i]
        dx = positions[i, 0] + s[0] - supports[i, 0]
        dy = positions[i, 1] + s[1] - supports[i, 1]
        vertical2 = reach[i] * reach[i] - dx * dx - dy * dy
        if vertical2 > 0.0:
            caps[i] = supports[i, 2] + math.sqrt(vertical2) - s[2]
    return caps


def reach_correction(height_m: float, pitch_rad: float, caps: np.ndarray, shoulders: np.ndarray) -> tuple[float, float]:
    """How far to lower the torso [m] and how much to pitch it nose down [rad] (about the heading's y axis, from its
    pitch ``pitch_rad``, nose up negative) so that every leg's shoulder comes down to its cap (:func:`reach_caps`)
    while the other pair's shoulders keep their height. The front pair (shoulders at +x in the base frame) must come
    down by the most any front leg's does, D_f, the hind pair by D_h. Lowering by (D_f + D_h)/2 and pitching to
    sin θ' = sin θ + (D_f − D_h) / (2 l) (l: the shoulders' mean distance along x from the base) moves the shoulders'
    heights by exactly that, with no roll; their horizontal positions move by l (cos θ' − cos θ). A torso at
    ``height_m`` is the uncorrected one; (0, 0) when every cap is above it."""
    need = np.maximum(height_m - caps, 0.0)
    front = shoulders[:, 0] > 0
    d_front = float(need[front].max()) if front.any() else 0.0
    d_hind = float(need[~front].max()) if (~front).any() else 0.0
    if d_front == 0.0 and d_hind == 0.0:
        return 0.0, 0.0
    lever = float(np.mean(np.abs(shoulders[:, 0])))
    sine = min(max(math.sin(pitch_rad) + (d_front - d_hind) / (2.0 * lever), -1.0), 1.0)
    return (d_front + d_hind) / 2.0, math.asin(sine) - pitch_rad
