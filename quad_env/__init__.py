"""Simulated ANYmal B (MuJoCo) and its Gymnasium environments.

``import quad_env`` registers:

* ``quad_env/AnymalTorque-v0``: 12 joint torques at 400 Hz (:class:`quad_env.envs.torque_env.AnymalTorqueEnv`);
* ``quad_env/AnymalResidual-v0``: a 50 Hz residual policy over the impedance + QP controller
  (:class:`quad_env.envs.residual_env.AnymalResidualEnv`), over the static walk or (``gait="trot"``) the trot;
* ``quad_env/AnymalJointPD-v0``: the from-scratch baseline, 50 Hz joint-position offsets under a 400 Hz joint PD
  (:class:`quad_env.envs.joint_pd_env.AnymalJointPDEnv`).
"""

import os

# Offscreen rendering by default (headless machines); MuJoCo reads this when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

from gymnasium.envs.registration import register, registry

from quad_env.sim.scene import Push, ScenarioConfig, make_scenario

if "quad_env/AnymalTorque-v0" not in registry:
    register(
        id="quad_env/AnymalTorque-v0",
        entry_point="quad_env.envs.torque_env:AnymalTorqueEnv",
        max_episode_steps=4000,
    )

if "quad_env/AnymalResidual-v0" not in registry:
    register(
        id="quad_env/AnymalResidual-v0",
        entry_point="quad_env.envs.residual_env:AnymalResidualEnv",
        max_episode_steps=500,
    )

if "quad_env/AnymalJointPD-v0" not in registry:
    register(
        id="quad_env/AnymalJointPD-v0",
        entry_point="quad_env.envs.joint_pd_env:AnymalJointPDEnv",
        max_episode_steps=500,
    )

__all__ = ["Push", "ScenarioConfig", "make_scenario"]
