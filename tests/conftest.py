"""Shared fixtures: the two engines loaded from the same URDF."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: offscreen rendering

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from controllers.dynamics.model import RobotModel, load_robot_model
from quad_env.sim.conventions import EngineMap
from quad_env.sim.model import robot_mjspec


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return load_robot_model()


@pytest.fixture(scope="session")
def mj_model() -> mujoco.MjModel:
    """The robot alone (no floor): free-floating dynamics comparisons."""
    return robot_mjspec().compile()


@pytest.fixture(scope="session")
def engine_map(mj_model) -> EngineMap:
    return EngineMap.from_model(mj_model)


def random_configuration(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    """A random Pinocchio configuration: base anywhere near the origin, any orientation, joints in ±π."""
    q = pin.randomConfiguration(model, -np.pi * np.ones(model.nq), np.pi * np.ones(model.nq))
    q[:3] = rng.uniform(-1.0, 1.0, 3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] = rng.uniform(-np.pi, np.pi, 12)
    return q
