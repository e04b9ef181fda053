"""Simulated ANYmal B (MuJoCo) and its Gymnasium environments.

``import quad_env`` registers:

* ``quad_env/AnymalTorque-v0``: 12 joint torques at 400 Hz (:class:`quad_env.torque_env.AnymalTorqueEnv`).
"""

from gymnasium.envs.registration import register, registry

from quad_env.scene import Push, ScenarioConfig, make_scenario

if "quad_env/AnymalTorque-v0" not in registry:
    register(
        id="quad_env/AnymalTorque-v0",
        entry_point="quad_env.torque_env:AnymalTorqueEnv",
        max_episode_steps=4000,
    )

__all__ = ["Push", "ScenarioConfig", "make_scenario"]
