"""Compile the ANYmal URDF into a MuJoCo model through ``MjSpec``.

The same URDF file that Pinocchio loads (``controllers.assets.anymal_urdf_path``) is parsed by
MuJoCo's URDF importer; this module then makes the spec a valid floating-base robot:

* the ``base`` link's dummy inertia (1e-6 with 1e-6 products, not positive definite) is replaced by a
  valid diagonal one of the same tiny mass;
* a free joint is added to ``base`` (the URDF importer welds the root otherwise);
* static (fixed-joint) links are kept as separate bodies, so that a payload body welded to the torso
  can change its mass at run time (mass ramp of the payload experiment);
* one torque motor per joint, ``ctrl`` in N·m, clamped to ±``torque_limit_Nm``;
* robot geoms collide with the world only, never with each other (docs/equations.md §9, trap 1), and the
  foot adapter cylinders (which reach the ground beside the foot sphere) not at all;
* each foot sphere is named ``<LEG>_foot`` with point contact (condim 3); sites ``<LEG>_FOOT`` (URDF
  foot frame) and ``<LEG>_FOOT_CENTER`` (sphere centre) are added for kinematics checks.
"""

from __future__ import annotations

import mujoco

from controllers.assets import anymal_urdf_path, foot_sphere
from controllers.legs import LEGS

ROBOT_CONTYPE = 2
"""Collision bit of robot geoms: they collide with geoms whose conaffinity has this bit (the world)."""
WORLD_CONTYPE = 1
"""Collision bit of world geoms."""


def robot_spec(torque_limit_Nm: float = 40.0) -> mujoco.MjSpec:
    """An ``MjSpec`` of ANYmal B compiled from the example-robot-data URDF.

    Args:
        torque_limit_Nm: symmetric motor torque limit [N·m] (ANYdrive-like default, docs/equations.md §8).
    """
    if not torque_limit_Nm > 0:
        raise ValueError(f"torque_limit_Nm must be > 0, got {torque_limit_Nm}")
    path = anymal_urdf_path()
    spec = mujoco.MjSpec.from_string(path.read_text())
    spec.modelname = "anymal_b"
    spec.compiler.fusestatic = False
    spec.compiler.discardvisual = True

    base = spec.body("base")
    base.fullinertia = [base.mass, base.mass, base.mass, 0.0, 0.0, 0.0]
    base.add_freejoint(name="root")

    for geom in spec.geoms:
        geom.contype = ROBOT_CONTYPE
        geom.conaffinity = WORLD_CONTYPE
        geom.condim = 3

    sphere = foot_sphere(path)
    for leg in LEGS:
        # The adapter cylinder ends at the foot frame and reaches the ground beside the sphere; the
        # sphere must be the foot's only contact (point-foot model), so the adapter never collides.
        for geom in spec.body(f"{leg}_ADAPTER").geoms:
            geom.contype = 0
            geom.conaffinity = 0
        foot = spec.body(f"{leg}_FOOT")
        geom = foot.first_geom()
        if geom is None or geom.type != mujoco.mjtGeom.mjGEOM_SPHERE:
            raise ValueError(f"{leg}_FOOT in {path} has no collision sphere")
        geom.name = f"{leg}_foot"
        foot.add_site(name=f"{leg}_FOOT", pos=[0.0, 0.0, 0.0], size=[0.005, 0, 0])
        foot.add_site(name=f"{leg}_FOOT_CENTER", pos=list(sphere.center_in_foot_frame), size=[0.005, 0, 0])

    # One motor per joint, in MuJoCo's joint order (conventions.py permutes to the controller's order).
    for joint in spec.joints:
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        act = spec.add_actuator(name=joint.name, target=joint.name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_motor()
        act.ctrllimited = True
        act.ctrlrange = [-torque_limit_Nm, torque_limit_Nm]
        act.forcelimited = True
        act.forcerange = [-torque_limit_Nm, torque_limit_Nm]
    return spec
