"""The Pinocchio model of a robot (a :class:`~controllers.robots.RobotSpec`; ANYmal B by default).

The model is built from the same URDF that MuJoCo compiles (see ``quad_env.sim``), with a free-flyer
root. Two operational frames are added per foot: ``<LEG>_FOOT_CENTER`` at the centre of the foot's
collision sphere. The contact point used by the controllers is the bottom of that sphere,
``centre - r n`` for the terrain normal ``n`` (docs/equations.md §9, trap 2), computed in
:mod:`controllers.dynamics.terms`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from controllers.dynamics.tree_dynamics import TreeParameters, tree_parameters
from controllers.robots import DEFAULT_ROBOT, RobotSpec, robot_spec
from controllers.robots.spec import foot_contact


@dataclass(frozen=True)
class RobotModel:
    """Pinocchio model plus the frame ids the controllers need.

    Attributes:
        model: ``pin.Model`` with a free-flyer root (nq = 7 + joints, nv = 6 + joints).
        foot_frame_ids: frame id of ``<LEG>_FOOT`` per leg (URDF foot frame).
        foot_center_frame_ids: frame id of ``<LEG>_FOOT_CENTER`` per leg (sphere centre).
        base_frame_id: frame id of the ``base`` link.
        foot_radius: foot sphere radius [m].
        mass: total mass [kg].
        nominal_q: the nominal standing configuration (base at the origin, read-only).
        spec: the robot's :class:`~controllers.robots.RobotSpec`.
    """

    model: pin.Model
    foot_frame_ids: dict[str, int]
    foot_center_frame_ids: dict[str, int]
    base_frame_id: int
    foot_radius: float
    mass: float
    nominal_q: np.ndarray = field(repr=False)
    spec: RobotSpec = field(default_factory=lambda: robot_spec(DEFAULT_ROBOT), repr=False)

    @property
    def legs(self) -> tuple[str, ...]:
        """Leg names in the controller's order."""
        return self.spec.legs

    @property
    def task_frame_ids(self) -> tuple[int, ...]:
        """The sphere-centre frames (leg order) and the base frame."""
        return (*(self.foot_center_frame_ids[leg] for leg in self.spec.legs), self.base_frame_id)

    @functools.cached_property
    def tree(self) -> TreeParameters:
        """The kinematic tree and the task frames as arrays for the compiled terms (computed once)."""
        return tree_parameters(self.model, self.task_frame_ids)

    @functools.cached_property
    def scratch_data(self) -> pin.Data:
        """One ``pin.Data`` for quick kinematics queries (the gaits' foot positions), reused: not thread-safe."""
        return self.model.createData()

    def create_data(self) -> pin.Data:
        """A fresh ``pin.Data`` for :attr:`model`."""
        return self.model.createData()


def load_robot_model(robot: str | RobotSpec = DEFAULT_ROBOT, urdf_path: Path | None = None) -> RobotModel:
    """Build the Pinocchio model of ``robot`` (a name or a spec) from its URDF (free-flyer root,
    sphere-centre frames); ``urdf_path`` overrides the file (it must describe the same robot)."""
    spec = robot_spec(robot)
    if urdf_path is not None:
        path = Path(urdf_path)
        model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    elif spec.repair_inertias:
        path = spec.urdf_path()
        model = pin.buildModelFromXML(spec.urdf_text(), pin.JointModelFreeFlyer())
    else:
        path = spec.urdf_path()
        model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    names = [model.names[i] for i in range(2, model.njoints)]
    if tuple(names) != spec.joint_names:
        raise ValueError(f"unexpected joint order in {path}: {names}; expected {spec.joint_names}")
    sphere = spec.foot_contact() if urdf_path is None else foot_contact(Path(urdf_path).read_text(),
                                                                          tuple(spec.foot_link(leg) for leg in spec.legs))
    foot_ids: dict[str, int] = {}
    center_ids: dict[str, int] = {}
    for leg in spec.legs:
        fid = model.getFrameId(spec.foot_link(leg))
        if fid >= model.nframes:
            raise ValueError(f"URDF {path} has no frame {spec.foot_link(leg)}")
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
    q0[7:] = spec.nominal_joint_vector()
    q0.setflags(write=False)
    return RobotModel(
        model=model,
        foot_frame_ids=foot_ids,
        foot_center_frame_ids=center_ids,
        base_frame_id=model.getFrameId(spec.base_link),
        foot_radius=sphere.radius,
        mass=float(pin.computeTotalMass(model)),
        nominal_q=q0,
        spec=spec,
    )


@functools.lru_cache(maxsize=8)
def default_robot_model(robot: str = DEFAULT_ROBOT) -> RobotModel:
    """The model of ``robot`` (ANYmal B by default), loaded once per process (it is only read, never changed)."""
    return load_robot_model(robot)
