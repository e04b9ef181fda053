"""A fixed, open-loop drive of :class:`controllers.gaits.trot.TrotGait` on a plane: synthetic measured states, command
changes, period / apex / feedback-gain residuals and a stop, and the references the gait returns, packed per tick.

``tests/data/trot_reference_trace.npz`` holds this drive's output as computed by the NumPy implementation of the
trot's reference that the compiled kernel (:mod:`controllers.gaits.trot_reference`) replaced; ``test_trot.py`` replays the
drive and compares. Regenerate it only for an intended change of the trot's rules: ``python -m tests.trot_trace``.
The slope drive was regenerated from the compiled kernel when the trot's torso came to stand above its support along
gravity on slopes (``TrotConfig.stand_along_gravity``); the flat drive is still the NumPy implementation's. Both
drives run without the velocity lead (``TrotConfig.max_velocity_lead_mps`` = inf), which came later: their synthetic
base lags by more than it, and ``test_trot.py`` tests the lead on its own. They also keep the torso at the robot's
standing height, at once from the reset (the trot's lower height, ``TROT_HEIGHT_SHARE``, and its start ease came later).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from controllers.dynamics.model import RobotModel
from controllers.gaits.trot import TrotConfig, TrotGait
from controllers.gaits.trot_reference import MEM_HEIGHT_EASE
from controllers.state import RobotState
from controllers.terrain import plane

TRACE_PATH = Path(__file__).parent / "data" / "trot_reference_trace.npz"
DT = 1.0 / 400.0
TICKS = 1600
"""4 s: a 0.5 s stand, then trotting through the events of :func:`_events` (a stop at 2.5 s)."""
KEEP_EVERY = 3
"""The trace keeps every third tick's reference (every tick is computed: the gait has state)."""
SLOPE_DEG = 12.0


def _events(gait: TrotGait, k: int) -> None:
    """What a user or a residual policy does to the gait at tick ``k``."""
    if k == 0:
        gait.set_command(0.5, 0.1, 0.2)
    elif k == 500:
        gait.set_command(-0.3, 0.2, -0.4)
    elif k == 650:
        gait.set_timing(0.55, 0.12, 0.08)  # a shorter period mid-swing, a higher apex, more feedback
    elif k == 820:
        gait.set_timing(0.66, 0.08, 0.03)
    elif k == 900:
        gait.set_command(1.0, -0.2, 0.0)
    elif k == 1000:
        gait.stop()


def measured_state(robot: RobotModel, k: int, normal: np.ndarray) -> RobotState:
    """A synthetic measured state at tick ``k``: the base follows the commands loosely (it lags, so the reference's
    lead limit acts), bobs 2 cm (so descending feet meet the ground early), rolls and pitches a little, and the
    joints wobble about the nominal posture."""
    t = k * DT
    q = np.array(robot.nominal_q, dtype=float)
    x = 0.25 * max(0.0, t - 0.5) + 0.02 * math.sin(3.1 * t)
    y = 0.03 * math.sin(1.3 * t)
    yaw = 0.1 * max(0.0, t - 0.5) + 0.05 * math.sin(0.7 * t)
    roll, pitch = 0.03 * math.sin(5.0 * t), 0.04 * math.sin(4.0 * t + 0.3)
    h = robot.spec.standing_height_m - 0.01 + 0.02 * math.sin(2 * math.pi * t / 0.31)
    q[:3] = np.array([x, y, 0.0]) + h * normal
    cr, sr, cp, sp, cy, sy = (math.cos(roll / 2), math.sin(roll / 2), math.cos(pitch / 2), math.sin(pitch / 2),
                              math.cos(yaw / 2), math.sin(yaw / 2))
    q[3:7] = [sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
              cr * cp * cy + sr * sp * sy]  # (x, y, z, w), Pinocchio's order
    q[7:] += 0.06 * np.sin(2 * math.pi * t / 0.6 + np.arange(12))
    v = np.zeros(18)
    v[:3] = [0.25 + 0.06 * math.cos(3.1 * t), 0.04 * math.cos(1.3 * t), 0.12 * math.cos(2 * math.pi * t / 0.31)]
    v[5] = 0.1
    return RobotState(q=q, v=v, t=t)


def drive(robot: RobotModel, slope: bool) -> np.ndarray:
    """The packed references (every KEEP_EVERY-th of TICKS, × 81) of the drive on a flat floor or a ``SLOPE_DEG`` slope: stance (4), torso
    position, rotation, velocity, acceleration, angular velocity, foot positions, velocities, accelerations, f_min,
    f_max, normals (each flattened)."""
    a = math.radians(SLOPE_DEG) if slope else 0.0
    normal = np.array([-math.sin(a), 0.0, math.cos(a)])
    terrain = plane(point=(0.0, 0.0, 0.02 if slope else 0.0), normal=normal)
    gait = TrotGait(robot, TrotConfig(beyond_envelope=True, max_velocity_lead_mps=math.inf,
                                      height_m=robot.spec.standing_height_m), terrain=terrain)
    gait.reset(measured_state(robot, 0, normal))
    gait._mem[MEM_HEIGHT_EASE] = 0.0  # the recorded rules stood the torso at its height at once (no start ease)
    rows = []
    for k in range(TICKS):
        _events(gait, k)
        r = gait.reference(k * DT, measured_state(robot, k, normal) if k % 7 else None)  # now and then no state
        rows.append(np.concatenate([np.array(r.stance, dtype=float), r.torso_pos, r.torso_rot.ravel(), r.torso_vel,
                                    r.torso_acc, r.torso_angvel, r.foot_pos.ravel(), r.foot_vel.ravel(),
                                    r.foot_acc.ravel(), r.f_min_N, r.f_max_N, r.normals.ravel()]))
    return np.array(rows[::KEEP_EVERY])


def main() -> None:
    from controllers.dynamics.model import load_robot_model

    robot = load_robot_model()
    TRACE_PATH.parent.mkdir(exist_ok=True)
    np.savez_compressed(TRACE_PATH, flat=drive(robot, False), slope=drive(robot, True))
    print(f"wrote {TRACE_PATH}")


if __name__ == "__main__":
    main()
