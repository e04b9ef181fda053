"""The Pinocchio model of ANYmal B used by every controller.

The model is built from the same URDF that MuJoCo compiles (see ``quad_env.model``), with a free-flyer
root. Two operational frames are added per foot: ``<LEG>_FOOT_CENTER`` at the centre of the foot's
collision sphere. The contact point used by the controllers is the bottom of that sphere,
``centre - r n`` for the terrain normal ``n`` (docs/equations.md §9, trap 2), computed in
:mod:`controllers.terms`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from controllers.assets import anymal_urdf_path, foot_sphere
from controllers.legs import JOINT_NAMES, LEGS, nominal_joint_vector
from controllers.tree_dynamics import TreeParameters, tree_parameters


@dataclass(frozen=True)
class RobotModel:
    """Pinocchio model plus the frame ids the controllers need.

    Attributes:
        model: ``pin.Model`` with a free-flyer root (nq = 19, nv = 18).
        foot_frame_ids: frame id of ``<LEG>_FOOT`` per leg (URDF foot frame).
        foot_center_frame_ids: frame id of ``<LEG>_FOOT_CENTER`` per leg (sphere centre).
        base_frame_id: frame id of the ``base`` link.
        foot_radius: foot sphere radius [m].
        mass: total mass [kg].
    """

    model: pin.Model
    foot_frame_ids: dict[str, int]
    foot_center_frame_ids: dict[str, int]
    base_frame_id: int
    foot_radius: float
    mass: float
    nominal_q: np.ndarray = field(repr=False)

    @property
    def task_frame_ids(self) -> tuple[int, ...]:
        """The four sphere-centre frames (``LEGS`` order) and the base frame."""
        return (*(self.foot_center_frame_ids[leg] for leg in LEGS), self.base_frame_id)

    @functools.cached_property
    def tree(self) -> TreeParameters:
        """The kinematic tree and the task frames as arrays for the compiled terms (computed once)."""
        return tree_parameters(self.model, self.task_frame_ids)

    def create_data(self) -> pin.Data:
        """A fresh ``pin.Data`` for :attr:`model`."""
        return self.model.createData()


def load_robot_model(urdf_path: Path | None = None) -> RobotModel:
    """Build the Pinocchio ANYmal model from the URDF (free-flyer root, sphere-centre frames)."""
    path = Path(urdf_path) if urdf_path is not None else anymal_urdf_path()
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    names = [model.names[i] for i in range(2, model.njoints)]
    if tuple(names) != JOINT_NAMES:
        raise ValueError(f"unexpected joint order in {path}: {names}; expected {JOINT_NAMES}")
    sphere = foot_sphere(path)
    foot_ids: dict[str, int] = {}
    center_ids: dict[str, int] = {}
    for leg in LEGS:
        fid = model.getFrameId(f"{leg}_FOOT")
        if fid >= model.nframes:
            raise ValueError(f"URDF {path} has no frame {leg}_FOOT")
        foot_ids[leg] = fid
        parent = model.frames[fid]
        offset = pin.SE3(np.eye(3), np.array(sphere.center_in_foot_frame))
        center = pin.Frame(
            f"{leg}_FOOT_CENTER",
            parent.parentJoint,
            fid,
            parent.placement * offset,
            pin.FrameType.OP_FRAME,
        )
        center_ids[leg] = model.addFrame(center)
    q0 = pin.neutral(model)
    q0[7:] = nominal_joint_vector()
    q0.setflags(write=False)
    return RobotModel(
        model=model,
        foot_frame_ids=foot_ids,
        foot_center_frame_ids=center_ids,
        base_frame_id=model.getFrameId("base"),
        foot_radius=sphere.radius,
        mass=float(pin.computeTotalMass(model)),
        nominal_q=q0,
    )


@functools.lru_cache(maxsize=1)
def default_robot_model() -> RobotModel:
    """The example-robot-data ANYmal model, loaded once per process (it is only read, never changed)."""
    return load_robot_model()
