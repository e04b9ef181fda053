"""Settings shared by the experiments and helpers to build envs, controllers, gaits, and write outputs."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import quad_env  # noqa: F401  (registers the envs)
from controllers.config import ControllerConfig
from controllers.controller import ImpedanceQPController
from controllers.gait import StandGait, StaticWalkGait, WalkConfig, foot_contact_points
from controllers.hqp import HQPConfig, HQPController
from controllers.robot import default_robot_model
from controllers.robots import DEFAULT_ROBOT, robot_spec
from quad_env.scene import ScenarioConfig

GAITS = ("walk", "trot")
"""The gaits ``quad-eval --gait`` names (the walk experiment's)."""
CONTROLLERS = ("pc", "hqp")
"""pc: the proposed impedance + QP controller; hqp: the hierarchical-QP baseline."""
REGULARISERS = {
    "default": "this project's: ε‖N_A τ‖² plus a load-weighted penalty on tangential contact forces (QPConfig)",
    "paper": "the paper's minimum torque (33) alone: ε‖N_A τ‖² (QPConfig.tangential_weight = 0)",
}
"""The proposed controller's QP regularisers (its internal contact forces): ``--regulariser``."""

PUSH_DIRECTIONS = {
    "down": (0.0, 0.0, -1.0),
    "up": (0.0, 0.0, 1.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
    "forward": (1.0, 0.0, 0.0),
    "backward": (-1.0, 0.0, 0.0),
}


@dataclass(frozen=True)
class Settings:
    """Command-line settings of an evaluation run (units in the names)."""

    seed: int = 0
    duration_s: float | None = None
    push_N: float = 30.0
    push_dir: str = "down"
    payload_kg: float = 0.0
    floor_mu: float = 1.0
    controller_mu: float = 0.5
    slope_deg: float = 0.0
    slope_floor_mu: float = 0.8
    command_vx_mps: float = 0.1
    command_vy_mps: float = 0.0
    yaw_rate_radps: float = 0.0
    gait: str = "walk"
    controller: str = "pc"
    regulariser: str = "default"
    progress: bool = True
    video: bool = False
    jobs: int = 1
    robot: str = DEFAULT_ROBOT

    def __post_init__(self) -> None:
        robot_spec(self.robot)  # ValueError naming the accepted robots
        self._check()

    def _check(self) -> None:
        if self.push_dir not in PUSH_DIRECTIONS:
            raise ValueError(f"push direction must be one of {sorted(PUSH_DIRECTIONS)}, got {self.push_dir!r}")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration must be > 0 s, got {self.duration_s}")
        if not (math.isfinite(self.slope_floor_mu) and self.slope_floor_mu > 0.1):
            raise ValueError(f"slope floor μ must be a finite number > 0.1, got {self.slope_floor_mu}")
        if not (isinstance(self.jobs, int) and self.jobs >= 1):
            raise ValueError(f"jobs must be an integer >= 1, got {self.jobs!r}")
        if self.gait not in GAITS:
            raise ValueError(f"gait must be one of {GAITS}, got {self.gait!r}")
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.regulariser not in REGULARISERS:
            raise ValueError(f"regulariser must be one of {tuple(REGULARISERS)}, got {self.regulariser!r}")
        if self.regulariser != "default" and self.controller != "pc":
            raise ValueError(f"the {self.regulariser!r} regulariser is the proposed controller's (pc); the HQP "
                             "baseline's last level has its own (HQPConfig)")

    @property
    def qp_regulariser(self) -> str:
        """What chooses the internal contact forces of ``controller``: a key of REGULARISERS, or "hqp"."""
        return "hqp" if self.controller == "hqp" else self.regulariser

    def replace(self, **changes: Any) -> Settings:
        return dataclasses.replace(self, **changes)


def robot(name: str = DEFAULT_ROBOT):
    """The Pinocchio model of robot ``name``, loaded once per process."""
    return default_robot_model(name)


def scenario_for(settings: Settings, **fields: Any) -> ScenarioConfig:
    """The scenario of ``fields`` with the settings' robot."""
    return ScenarioConfig(robot=settings.robot, **fields)


def default_controller_config(robot_name: str = DEFAULT_ROBOT) -> ControllerConfig:
    """The proposed controller's configuration for a robot: the defaults (ANYmal B's, the paper's) with the
    impedance gains scaled by the robot's mass (the RobotSpec gain rule) and its torque limit."""
    if robot_name == DEFAULT_ROBOT:
        return ControllerConfig()
    return ControllerConfig.for_robot(robot(robot_name))


def default_hqp_config(robot_name: str = DEFAULT_ROBOT) -> HQPConfig:
    """The HQP baseline's configuration for a robot: the defaults with the robot's torque limit."""
    if robot_name == DEFAULT_ROBOT:
        return HQPConfig()
    return HQPConfig(torque_limit_Nm=robot(robot_name).spec.torque_limit_Nm)


def make_trot_controller(settings: Settings):
    """The controller of ``settings`` for trotting: the P.C. with :func:`controllers.trot.trot_controller_config`
    (the torso's vertical gains raised), the HQP with its swing level above the torso's
    (``HQPConfig.swing_above_torso``)."""
    from controllers.trot import trot_controller_config

    if settings.controller == "hqp":
        return make_controller(settings, dataclasses.replace(default_hqp_config(settings.robot), swing_above_torso=True))
    return make_controller(settings, trot_controller_config(default_controller_config(settings.robot)))


def touchdowns(log, robot_name: str) -> list[tuple[int, np.ndarray]]:
    """(leg, where its foot stood [m, world]) at every touchdown of ``log``: a tick where the gait's stance flag turns on."""
    st = log.stance.astype(bool)
    model = robot(robot_name)
    out = []
    for i in np.flatnonzero(np.any(st[1:] & ~st[:-1], axis=1)) + 1:
        feet = foot_contact_points(model, log.q[i], log.normals[i, 0])
        out += [(leg, feet[leg]) for leg in range(4) if st[i, leg] and not st[i - 1, leg]]
    return out


def make_env(scenario: ScenarioConfig, render: bool = False, reset_noise_scale: float | None = None):
    """``AnymalTorque-v0`` without a time limit (the experiment sets the duration); the env's default
    joint-angle noise at reset unless ``reset_noise_scale`` [rad] is given."""
    kwargs: dict[str, Any] = {"render_mode": "rgb_array", "width": 480, "height": 360} if render else {}
    if reset_noise_scale is not None:
        kwargs["reset_noise_scale"] = reset_noise_scale
    return gym.make("quad_env/AnymalTorque-v0", scenario=scenario, max_episode_steps=None, **kwargs).unwrapped


def video_path(settings: Settings, out: Path, name: str) -> Path | None:
    """``out/<name>.mp4`` when videos are on, else None."""
    return out / f"{name}.mp4" if settings.video else None


def make_controller(settings: Settings, config: ControllerConfig | HQPConfig | None = None, kind: str | None = None):
    """The controller named by ``kind`` (default ``settings.controller``) with the settings' friction
    coefficient: the proposed controller (P.C.) or the HQP baseline. ``config`` must match the kind
    (a ``ControllerConfig`` for P.C., an ``HQPConfig`` for the HQP); its μ is replaced by the settings',
    and for the P.C. with ``settings.regulariser == "paper"`` its tangential weight by 0."""
    kind = kind or settings.controller
    expected = HQPConfig if kind == "hqp" else ControllerConfig
    if config is not None and not isinstance(config, expected):
        raise ValueError(f"controller {kind!r} needs a {expected.__name__}, got {type(config).__name__}")
    if kind == "hqp":
        hqp = config or default_hqp_config(settings.robot)
        return HQPController(dataclasses.replace(hqp, mu=settings.controller_mu), robot(settings.robot))
    cfg = config or default_controller_config(settings.robot)
    qp = dataclasses.replace(cfg.qp, mu=settings.controller_mu)
    if settings.regulariser == "paper":
        qp = dataclasses.replace(qp, tangential_weight=0.0)
    return ImpedanceQPController(dataclasses.replace(cfg, qp=qp), robot(settings.robot))


def stand_gait(scenario: ScenarioConfig) -> StandGait:
    """The stand of the scenario's robot on its terrain."""
    return StandGait(robot(scenario.robot), terrain=scenario.ground)


def walk_gait(settings: Settings, scenario: ScenarioConfig, **changes: Any) -> StaticWalkGait:
    """The static walk at the settings' command, of the scenario's robot on its terrain; ``changes`` are
    further WalkConfig fields."""
    return StaticWalkGait(robot(scenario.robot), WalkConfig(vx_mps=settings.command_vx_mps, vy_mps=settings.command_vy_mps,
                                                            yaw_rate_radps=settings.yaw_rate_radps, **changes),
                          terrain=scenario.ground)


def settings_gait(settings: Settings, scenario: ScenarioConfig, beyond_envelope: bool = False):
    """The gait ``settings.gait`` names at the settings' command (the walk: :func:`walk_gait`; the trot:
    ``controllers.trot.TrotGait``), each refusing a command outside its measured envelope unless
    ``beyond_envelope`` (the sweeps that measure how far a gait goes)."""
    if settings.gait == "walk":
        return walk_gait(settings, scenario, beyond_envelope=beyond_envelope)
    from controllers.trot import TrotConfig, TrotGait

    return TrotGait(robot(scenario.robot), TrotConfig(vx_mps=settings.command_vx_mps, vy_mps=settings.command_vy_mps,
                                                      yaw_rate_radps=settings.yaw_rate_radps,
                                                      beyond_envelope=beyond_envelope), terrain=scenario.ground)


def write_json(out: Path, name: str, result: dict[str, Any]) -> Path:
    """Write ``out/<name>.json`` (sorted keys, plain floats)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.json"
    path.write_text(json.dumps(_plain(result), indent=2, sort_keys=True) + "\n")
    return path


def _plain(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def savefig(fig, out: Path, name: str) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path
