"""``quad_env/AnymalResidual-v0``: a residual policy over the impedance + QP controller.

The policy acts at 50 Hz (configurable); each action holds for the 400 Hz control ticks in between,
where the analytic controller of Xin et al. (2020) computes the torques. The action adjusts the
controller's references and gains through a bounded table; **action zero is the analytic controller
exactly** (``tests/test_residual_env.py`` checks bit-identity with the controller driving
``AnymalTorque-v0``). Whatever the policy does, the QP still enforces friction cones, unilateral
forces and torque limits.

## Action (``Box(-1, 1, (9,), float32)``)

=====  ==========================================  ===================================
index  adjustment                                  mapping of a ∈ [-1, 1]
=====  ==========================================  ===================================
0–2    torso position reference offset x, y, z     ±0.03 m (world axes)
3–4    torso roll, pitch reference offset           ±0.1 rad
5      torso stiffness multiplier                   2^a (damping × √(2^a))
6      swing-foot stiffness multiplier              2^a (damping × √(2^a))
7      swing apex height (at the next lift-off)     0.08 m + 0.04 a
8      friction coefficient the QP assumes          μ0 · 2^a (μ0 = 0.5)
=====  ==========================================  ===================================

Finite values outside [-1, 1] are clipped and counted in ``info["action_clipped"]``; wrong shape,
NaN or inf raise ``ValueError``.

## Observation (``Box(61,)`` float32), blocks of ``observation_structure``

gravity_b 3, base_lin_vel_b 3 [m/s], base_ang_vel_b 3 [rad/s], joint_pos 12 [rad], joint_vel 12 [rad/s],
gait_phase 2 (sin, cos), stance 4, command 1 [m/s], impedance_error 6 [m, rad], disturbance 6
(Kd·e / 100 [hN, hN·m]), last_action 9.

## Reward
Terms of :mod:`quad_env.rewards`, weighted in ``rewards.WEIGHTS`` and logged in ``info`` as
``reward_<term>``; the reward is their sum.

## Episode end
Terminated when the robot falls (``AnymalTorque-v0``'s thresholds); truncated at 500 policy steps
(10 s) by the registration, or when the physics diverges.

## Tasks
``task`` names a randomised distribution of :mod:`quad_env.tasks` (``flat``, ``payload``,
``friction``, ``push``, ``hard``, ``mixed``), drawn at every reset from ``self.np_random``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from controllers.config import ControllerConfig
from controllers.controller import ImpedanceQPController
from controllers.gait import StaticWalkGait, WalkConfig
from controllers.reference import Reference
from controllers.robot import default_robot_model
from controllers.robots import DEFAULT_ROBOT
from quad_env import rewards
from quad_env.loop import ControlLoop
from quad_env.metrics import policy_step_summary
from quad_env.observations import gravity_in_base
from quad_env.tasks import sample, task_by_name
from quad_env.torque_env import AnymalTorqueEnv, validate_action

ACTION_SIZE = 9
POSITION_OFFSET_M = 0.03
ANGLE_OFFSET_RAD = 0.1
APEX_M = 0.08
APEX_OFFSET_M = 0.04
MU0 = 0.5
_OFFSET_SCALE = np.array([POSITION_OFFSET_M] * 3 + [ANGLE_OFFSET_RAD] * 2)

OBSERVATION_BLOCKS = (
    ("gravity_b", 3), ("base_lin_vel_b", 3), ("base_ang_vel_b", 3), ("joint_pos", 12), ("joint_vel", 12),
    ("gait_phase", 2), ("stance", 4), ("command", 1), ("impedance_error", 6), ("disturbance", 6),
    ("last_action", ACTION_SIZE),
)

def _rpy(roll: float, pitch: float) -> np.ndarray:
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return Ry @ Rx


class AnymalResidualEnv(gym.Env, EzPickle):
    """Residual RL over the analytic controller; see the module docstring."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    def __init__(self, task: str = "flat", policy_hz: float = 50.0, reset_noise_scale: float = 0.02,
                 render_mode: str | None = None, robot: str = DEFAULT_ROBOT, camera: str = "track") -> None:
        EzPickle.__init__(self, task, policy_hz, reset_noise_scale, render_mode, robot, camera)
        self.task_name = task
        self.task = task_by_name(task)
        self.torque_env = AnymalTorqueEnv(reset_noise_scale=reset_noise_scale, render_mode=render_mode, robot=robot,
                                          camera=camera)
        self.robot = default_robot_model(robot)
        ticks = self.torque_env.scenario.control_hz / policy_hz
        if not (math.isfinite(ticks) and ticks >= 1 and abs(ticks - round(ticks)) < 1e-9):
            raise ValueError(f"policy_hz must divide the 400 Hz control rate, got {policy_hz}")
        self.ticks_per_step = round(ticks)
        self.render_mode = render_mode
        config = ControllerConfig() if robot == DEFAULT_ROBOT else ControllerConfig.for_robot(self.robot)
        self.controller = ImpedanceQPController(config, self.robot)
        self.observation_structure = dict(OBSERVATION_BLOCKS)
        n_obs = sum(self.observation_structure.values())
        self.observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32)
        self._last_action = np.zeros(ACTION_SIZE)
        self._clipped = 0
        self.command_mps = self.task.command_vx_mps[0]
        self._gait: StaticWalkGait | None = None
        self._last_ref: Reference | None = None
        self._last_out = None

    # --- Gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"unknown reset option(s) {sorted(options)}; AnymalResidual-v0 takes none")
        scenario, self.command_mps = sample(self.task, self.np_random)
        inner_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        current = self.torque_env.scenario
        changed = any(getattr(current, k) != v for k, v in scenario.items())
        self.torque_env.reset(seed=inner_seed, options={"scenario": scenario} if changed else None)
        self.controller.set_adjustments()
        self._gait = StaticWalkGait(self.robot, WalkConfig(vx_mps=self.command_mps),
                                    terrain=self.torque_env.scenario.ground)
        self._loop = ControlLoop(self.torque_env, self.controller, self._gait)
        state = self._loop.reset()
        self._last_action = np.zeros(ACTION_SIZE)
        self._clipped = 0
        self._last_ref = self._gait.reference(state.t, state)
        self._last_out = None
        return self._observation(state), {"task": self.task_name, "command_mps": self.command_mps,
                                          "scenario": self.torque_env.scenario}

    def step(self, action: Any):
        a = validate_action(action, ACTION_SIZE)
        clipped = np.clip(a, -1.0, 1.0)
        n_clipped = int(np.count_nonzero(clipped != a))
        self._clipped += n_clipped
        offsets = clipped[:5] * _OFFSET_SCALE
        self.controller.set_adjustments(2.0 ** clipped[5], 2.0 ** clipped[6],
                                        None if clipped[8] == 0.0 else MU0 * 2.0 ** clipped[8])
        self._gait.apex_m = APEX_M + APEX_OFFSET_M * clipped[7]
        rot = None if offsets[3] == 0.0 and offsets[4] == 0.0 else _rpy(offsets[3], offsets[4])
        shift = None if not np.any(offsets[:3]) else offsets[:3]
        limit = self.torque_env.scenario.motor_torque_limit_Nm
        sim = self.torque_env.sim
        dt = self.torque_env.scenario.control_dt_s
        n_max = self.ticks_per_step
        costs = np.empty(n_max)
        failed = np.zeros(n_max, dtype=bool)
        taus = np.empty((n_max, 12))
        forces = np.empty((n_max, 4, 3))
        stance = np.empty((n_max, 4), dtype=bool)
        foot_vel = np.empty((n_max, 4, 3))
        terminated = truncated = False
        n = 0
        loop = self._loop
        loop.adjust = None if shift is None and rot is None else (
            lambda r: r.with_torso(r.torso_pos + (0.0 if shift is None else shift),
                                   r.torso_rot if rot is None else r.torso_rot @ rot))
        apply = self.torque_env.apply_torques  # what AnymalTorque-v0.step does, without its observation and info
        for _ in range(n_max):
            _, ref, out, (terminated, truncated) = loop.tick(apply)
            costs[n], failed[n], taus[n], forces[n], stance[n] = out.qp_cost, out.qp_failed, out.tau, out.contact_forces, ref.stance
            foot_vel[n] = sim.foot_velocities()
            n += 1
            self._last_ref, self._last_out = ref, out
            if terminated or truncated:
                break
        # Per-step statistics of the n ticks run, in one compiled pass.
        mean_cost, failures, torque_saturated, friction_active, slip_max, slip_sum = policy_step_summary(
            costs[:n], failed[:n], taus[:n], forces[:n], stance[:n], foot_vel[:n], self._last_ref.normals, limit,
            self.controller.pyramid_mu)
        slip_distance = slip_sum * dt
        state = self.torque_env.robot_state()
        vx = float(sim.data.qvel[0])
        terms = {
            "alive": 0.0 if terminated else rewards.alive(),
            "velocity_tracking": rewards.velocity_tracking(vx, self.command_mps),
            "torso_error": rewards.torso_error(self._last_out.torso_error[:3]),
            "qp_cost": rewards.qp_cost(mean_cost),
            "slip": rewards.slip(slip_max),
            "action_rate": rewards.action_rate(clipped, self._last_action),
            "fall": rewards.fall(terminated),
        }
        weighted = rewards.weighted(terms)
        reward = float(sum(weighted.values()))
        self._last_action = clipped
        info = {
            **weighted,
            "qp_cost": mean_cost,
            "qp_failures": failures,
            "qp_failures_total": self.controller.qp_failures,
            "friction_constraints_active": friction_active,
            "torques_saturated": torque_saturated,
            "max_stance_slip_speed_mps": slip_max,
            "slip_distance_m": slip_distance,
            "action_clipped": n_clipped,
            "base_pos_w": sim.data.qpos[:3].copy(),
            "contact_forces_N": sim.contact_forces(),
            "diverged": bool(sim.diverged),
            "command_mps": self.command_mps,
            "fell": bool(terminated),
        }
        return self._observation(state), reward, bool(terminated), bool(truncated), info

    @property
    def walk_start_s(self) -> float:
        """Time after a reset at which the gait starts walking (it stands before) [s]."""
        return (self._gait.config if self._gait is not None else WalkConfig()).start_s

    @property
    def model(self):
        """The MuJoCo model under the controller (``mujoco.MjModel``), as Gymnasium's MuJoCo envs expose it."""
        return self.torque_env.model

    @property
    def data(self):
        """The MuJoCo data under the controller (``mujoco.MjData``); read it, do not write it."""
        return self.torque_env.data

    def render(self):
        return self.torque_env.render()

    def close(self) -> None:
        self.torque_env.close()

    # --- internals -----------------------------------------------------------------------------
    def _observation(self, state) -> np.ndarray:
        phase = self._gait.phase(state.t)
        out = self._last_out
        err = np.zeros(6) if out is None else out.torso_error
        dist = np.zeros(6) if out is None else out.disturbance / 100.0
        obs = np.concatenate([
            gravity_in_base(state), state.v[:3], state.v[3:6], state.joint_positions, state.joint_velocities,
            [math.sin(2 * math.pi * phase), math.cos(2 * math.pi * phase)],
            np.array(self._last_ref.stance, dtype=float), [self.command_mps], err, dist, self._last_action,
        ])
        return obs.astype(np.float32)
