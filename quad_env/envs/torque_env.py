"""``quad_env/AnymalTorque-v0``: ANYmal in MuJoCo, commanded by 12 joint torques at 400 Hz."""

from __future__ import annotations

import math
import os
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from mujoco import viewer
from numba import njit

from controllers.dynamics.checks import all_finite
from controllers.state import RobotState
from quad_env.envs.observations import TORQUE_OBSERVATION_BLOCKS, gravity_in_base, observation_structure
from quad_env.sim.scene import CAMERAS, ScenarioConfig, make_scenario, scenario_from
from quad_env.sim.simulation import FallThresholds, Simulation, float32_action_entry


def validate_action(action: Any, size: int) -> np.ndarray:
    """Return ``action`` as a float64 vector of ``size``; raise ``ValueError`` naming what is wrong."""
    try:
        raw = np.asarray(action)
    except (TypeError, ValueError):
        raise ValueError(f"action must be numeric with shape ({size},), got {action!r}") from None
    if raw.dtype.kind not in "fiu":
        raise ValueError(f"action must be numeric (a float or integer dtype) with shape ({size},), got dtype {raw.dtype}: {action!r}")
    arr = raw.astype(np.float64, copy=False)
    if arr.shape != (size,):
        raise ValueError(f"action must have shape ({size},), got shape {arr.shape}")
    if not all_finite(arr):
        bad = np.nonzero(~np.isfinite(arr))[0].tolist()
        raise ValueError(f"action contains NaN or inf at indices {bad}: {arr.tolist()}")
    return arr


@njit(cache=True)
def float32_torque_action(tau: np.ndarray, limit: float) -> np.ndarray:
    """The action that commands joint torques ``tau`` [N·m] through :meth:`AnymalTorqueEnv.step`:
    ``tau / limit`` rounded to float32 (the action space's dtype) and clipped to [-1, 1], as float64."""
    a = np.empty(tau.shape[0])
    for i in range(tau.shape[0]):
        a[i] = float32_action_entry(tau[i], limit)
    return a


def ticks_per_policy_step(control_hz: float, policy_hz: Any) -> int:
    """Control ticks per policy step of an env over the torque env: ``control_hz / policy_hz`` [-], which must be an
    integer ≥ 1; ``ValueError`` naming ``policy_hz`` otherwise (0, negative, not a number, not a divisor)."""
    if isinstance(policy_hz, bool) or not isinstance(policy_hz, (int, float)) or not policy_hz > 0:
        raise ValueError(f"policy_hz must be a rate > 0 Hz that divides the {control_hz:g} Hz control rate, got "
                         f"{policy_hz!r}")
    ticks = control_hz / policy_hz
    if not (math.isfinite(ticks) and ticks >= 1 and abs(ticks - round(ticks)) < 1e-9):
        raise ValueError(f"policy_hz must divide the {control_hz:g} Hz control rate, got {policy_hz}")
    return round(ticks)


def _refuse_deep_copy(self, memo):
    """Every env's ``__deepcopy__``: a ``TypeError`` saying what to do instead."""
    raise TypeError(f"{type(self).__name__} cannot be deep-copied: its MuJoCo data, controller and gait states are "
                    "not copied (a copy would step from a fresh, unreset world). Make another env with gym.make(...) "
                    "and reset it with the same seed (the episodes are deterministic); pickling rebuilds the env "
                    "from its arguments")


class OverTorqueEnv:
    """What an env built over an ``AnymalTorqueEnv`` (its ``torque_env``) hands through to it: the MuJoCo model and
    data, rendering and closing. List it before ``gym.Env`` among the bases."""

    torque_env: AnymalTorqueEnv

    @property
    def model(self):
        """The MuJoCo model under the env (``mujoco.MjModel``), as Gymnasium's MuJoCo envs expose it."""
        return self.torque_env.model

    @property
    def data(self):
        """The MuJoCo data under the env (``mujoco.MjData``); read it, do not write it."""
        return self.torque_env.data

    def render(self):
        return self.torque_env.render()

    __deepcopy__ = _refuse_deep_copy

    def close(self) -> None:
        self.torque_env.close()


class AnymalTorqueEnv(gym.Env, EzPickle):
    """ANYmal B on a MuJoCo floor, driven by joint torques.

    ## Action
    ``Box(-1, 1, (12,), float32)``: joint torques divided by the motor torque limit
    (``ScenarioConfig.motor_torque_limit_Nm``: 40 N·m for ANYmal B, 80 for ANYmal C; ``robot=`` picks
    the robot), joints in the controller's order LF, LH, RF, RH × HAA, HFE, KFE. One action is
    held for one 400 Hz control tick (2 physics steps of 1.25 ms by default). Finite values outside
    [-1, 1] are clipped and counted in ``info["action_clipped"]``; a wrong shape, NaN or inf raises
    ``ValueError``.

    ## Observation
    ``Box(50,)`` float64, the blocks of ``observation_structure`` in order:

    ==============  ====  ===========================================================
    block           size  content
    ==============  ====  ===========================================================
    base_height     1     m, base origin above the ground plane (along its normal)
    gravity_b       3     direction of gravity in the base frame (unit vector)
    base_lin_vel_b  3     m/s, base linear velocity, base frame
    base_ang_vel_b  3     rad/s, base angular velocity, base frame
    joint_pos       12    rad, joint angles
    joint_vel       12    rad/s, joint velocities
    foot_contact    4     1 if the foot touches the ground (LF, LH, RF, RH)
    last_action     12    previous normalised action
    ==============  ====  ===========================================================

    ## Reward
    ``reward = reward_survive + reward_forward + reward_ctrl`` with ``reward_survive = 1``,
    ``reward_forward`` = base velocity along world x [m/s], ``reward_ctrl = -1e-3·‖action‖²``; every
    term is in ``info``.

    ## Episode end
    Terminated when the base origin is less than ``fall_height_m`` (0.25 m) above the ground or the
    base tilts more than ``fall_tilt_rad`` (1.0 rad) from the ground normal. Truncated by the
    registration's ``max_episode_steps`` (4000 ticks = 10 s), or when the physics diverges
    (``info["diverged"]``).

    ## Full state for a controller
    :meth:`robot_state` returns a :class:`controllers.RobotState` (Pinocchio conventions).

    ## Arguments
    ``scenario`` (ScenarioConfig or dict of its fields), ``reset_noise_scale`` (uniform joint-angle
    noise at reset [rad], default 0.02), ``fall_height_m``, ``fall_tilt_rad``, ``render_mode``
    (``"rgb_array"``), ``width``/``height`` of rendered frames. ``reset(options={"scenario": {...}})``
    rebuilds the world with changed scenario fields.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 400}

    def __init__(
        self,
        scenario: ScenarioConfig | dict[str, Any] | None = None,
        reset_noise_scale: float = 0.02,
        fall_height_m: float = 0.25,
        fall_tilt_rad: float = 1.0,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        robot: str | None = None,
        camera: str = "track",
    ) -> None:
        EzPickle.__init__(
            self, scenario, reset_noise_scale, fall_height_m, fall_tilt_rad, render_mode, width, height, robot, camera
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if camera not in CAMERAS:
            raise ValueError(f"camera must be one of {sorted(CAMERAS)}, got {camera!r}")
        self.camera = camera
        self._viewer = None
        if not (math.isfinite(reset_noise_scale) and reset_noise_scale >= 0):
            raise ValueError(f"reset_noise_scale must be a finite number >= 0 rad, got {reset_noise_scale}")
        self.scenario = scenario_from(scenario)
        if robot is not None:  # ``gym.make(..., robot="anymal_c")``: the scenario's robot
            self.scenario = make_scenario(self.scenario, robot=robot)
        self.falls = FallThresholds(min_height_m=fall_height_m, max_tilt_rad=fall_tilt_rad)
        self.reset_noise_scale = float(reset_noise_scale)
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.sim = Simulation(self.scenario, self.falls)
        self.metadata = {**self.metadata, "render_fps": self.scenario.control_hz}  # one frame a step
        self._renderer: mujoco.Renderer | None = None
        self.observation_structure = observation_structure(TORQUE_OBSERVATION_BLOCKS)
        n_obs = sum(self.observation_structure.values())
        self.observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float64)
        self.n_joints = self.scenario.robot_spec.n_joints
        self.action_space = spaces.Box(-1.0, 1.0, (self.n_joints,), np.float32)
        self._last_action = np.zeros(self.n_joints)
        self._clipped = 0

    # --- Gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        if options.get("scenario") is None:
            options.pop("scenario", None)
        if "scenario" in options:
            new = options.pop("scenario")
            self.scenario = make_scenario(self.scenario, **new) if isinstance(new, dict) else scenario_from(new)
            self._close_renderer()
            self.sim = Simulation(self.scenario, self.falls)
        if options:
            raise ValueError(f"unknown reset option(s) {sorted(options)}; expected 'scenario'")
        qpos = self.sim.nominal_qpos
        qpos[7:] += self.np_random.uniform(-self.reset_noise_scale, self.reset_noise_scale, self.n_joints)
        self.sim.reset(qpos=qpos)
        self._last_action = np.zeros(self.n_joints)
        self._clipped = 0
        forces = self.sim.contact_forces()
        return self._observation(forces), self._info(forces)

    def apply_torques(self, tau: np.ndarray) -> tuple[bool, bool]:
        """Hold joint torques ``tau`` [N·m] (controller order) for one control tick exactly as
        ``step(tau / limit)`` would (the float32 action's rounding and clipping), without building the
        observation, the reward or ``info`` and without counting the action; returns (terminated, truncated).
        For a control loop stepping the physics itself (:mod:`quad_env.loop`, the residual env)."""
        sim = self.sim
        fell = sim.step_rounded(tau)  # sim.step(float32_torque_action(tau, limit) * limit), then sim.fallen()
        return fell and not sim.diverged, sim.diverged

    def step(self, action: Any):
        a = validate_action(action, self.n_joints)
        clipped = np.clip(a, -1.0, 1.0)
        n_clipped = int(np.count_nonzero(clipped != a))
        self._clipped += n_clipped
        self.sim.step(clipped * self.sim.torque_limit_Nm)
        self._last_action = clipped
        terms = self._reward_terms(clipped)
        reward = float(sum(terms.values()))
        truncated = bool(self.sim.diverged)
        terminated = self.sim.fallen() and not truncated
        forces = self.sim.contact_forces()
        info = self._info(forces)
        info.update(terms)
        info["action_clipped"] = n_clipped
        return self._observation(forces), reward, terminated, truncated, info

    def render(self):
        """``rgb_array``: a frame (height × width × 3, uint8) from the camera ``camera`` (track, side, top: they
        follow the robot); ``human``: MuJoCo's interactive viewer, synchronised with the simulation."""
        if self.render_mode == "human":
            if self._viewer is None:
                if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
                    raise RuntimeError("render_mode='human' opens MuJoCo's interactive viewer and needs a display "
                                       "(neither DISPLAY nor WAYLAND_DISPLAY is set); use render_mode='rgb_array' for "
                                       "frames")

                self._viewer = viewer.launch_passive(self.sim.model, self.sim.data)
            self._viewer.sync()
            return None
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.sim.model, height=self.height, width=self.width)
        self._renderer.update_scene(self.sim.data, camera=self.camera)
        return self._renderer.render()

    def close(self) -> None:
        self._close_renderer()

    __deepcopy__ = _refuse_deep_copy

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if getattr(self, "_viewer", None) is not None:
            self._viewer.close()
            self._viewer = None

    # --- full state ----------------------------------------------------------------------------
    @property
    def model(self) -> mujoco.MjModel:
        """The MuJoCo model of the current scenario (as Gymnasium's MuJoCo envs expose it; rebuilt when a
        reset changes the scenario)."""
        return self.sim.model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo data of the simulation (read it; writing it bypasses the env's bookkeeping)."""
        return self.sim.data

    def robot_state(self) -> RobotState:
        """Base pose, base twist, joint positions and velocities in the controller's conventions.

        See :class:`controllers.RobotState`: q = (base position [m], quaternion x, y, z, w, 12 joint
        angles [rad]); v = (base linear and angular velocity in the base frame, 12 joint velocities).
        """
        return self.sim.robot_state()

    # --- internals -----------------------------------------------------------------------------
    def _observation(self, forces: np.ndarray) -> np.ndarray:
        """The observation; ``forces`` are this step's contact forces per foot (4×3) [N]."""
        state = self.sim.robot_state()
        contact = ((forces * forces).sum(axis=1) > 1e-12).astype(np.float64)  # |f| > 1e-6 N
        return np.concatenate(
            [
                [self.sim.base_height()],
                gravity_in_base(state),
                state.v[:3],
                state.v[3:6],
                state.joint_positions,
                state.joint_velocities,
                contact,
                self._last_action,
            ]
        )

    def _reward_terms(self, action: np.ndarray) -> dict[str, float]:
        return {
            "reward_survive": 1.0,
            "reward_forward": float(self.sim.data.qvel[0]),
            "reward_ctrl": -1e-3 * float(action @ action),
        }

    def _info(self, forces: np.ndarray) -> dict[str, Any]:
        d = self.sim.data
        return {
            "time_s": self.sim.time,
            "base_pos_w": d.qpos[:3].copy(),
            "base_quat_wxyz": d.qpos[3:7].copy(),
            "base_lin_vel_w": d.qvel[:3].copy(),
            "base_ang_vel_b": d.qvel[3:6].copy(),
            "contact_forces_N": forces,
            "external_wrench_w": self.scenario.external_wrench_at(self.sim.time),
            "payload_kg": self.scenario.payload_mass_at(self.sim.time),
            "diverged": bool(self.sim.diverged),
            "actions_clipped_total": self._clipped,
            "scenario": self.scenario,
        }
