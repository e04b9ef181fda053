"""Compile a robot's URDF (its :class:`~controllers.robots.RobotSpec`) into a MuJoCo model through ``MjSpec``.

The same URDF text that Pinocchio loads (``RobotSpec.urdf_text``) is parsed by MuJoCo's URDF importer; this
module then makes the spec a valid floating-base robot:

* links without an ``<inertial>`` are massless, as the URDF means (MuJoCo would otherwise give them the
  inertia of their collision geoms); the base link's inertia is made a valid diagonal one of its mass (ANYmal
  B's dummy 1e-6 with 1e-6 products is not positive definite; a massless base gets 1e-9 kg);
* a free joint is added to the base (the URDF importer welds the root otherwise);
* static (fixed-joint) links are kept as separate bodies, so that a payload body welded to the torso
  can change its mass at run time (mass ramp of the payload experiment);
* one torque motor per joint, ``ctrl`` in N·m, clamped to ±``torque_limit_Nm`` (the spec's by default);
* robot geoms collide with the world only, never with each other (docs/equations.md §9, trap 1); the spec's
  ``non_colliding_links`` and every foot link's geoms other than its sphere not at all;
* each foot sphere is named ``<LEG>_foot`` with point contact (condim 3); sites ``<LEG>_FOOT`` (URDF
  foot frame) and ``<LEG>_FOOT_CENTER`` (sphere centre) are added for kinematics checks.
"""

from __future__ import annotations

import mujoco

from controllers.robots import DEFAULT_ROBOT, RobotSpec, robot_spec

ROBOT_CONTYPE = 2
"""Collision bit of robot geoms: they collide with geoms whose conaffinity has this bit (the world)."""
WORLD_CONTYPE = 1
"""Collision bit of world geoms."""


def robot_mjspec(robot: str | RobotSpec = DEFAULT_ROBOT, torque_limit_Nm: float | None = None) -> mujoco.MjSpec:
    """An ``MjSpec`` of ``robot`` (a name or a spec) compiled from its example-robot-data URDF.

    Args:
        robot: the robot (ANYmal B by default).
        torque_limit_Nm: symmetric motor torque limit [N·m]; None for the spec's (ANYmal B: 40, ANYdrive-like,
            docs/equations.md §8).
    """
    rs = robot_spec(robot)
    limit = rs.torque_limit_Nm if torque_limit_Nm is None else torque_limit_Nm
    if not limit > 0:
        raise ValueError(f"torque_limit_Nm must be > 0, got {limit}")
    spec = mujoco.MjSpec.from_string(rs.urdf_text())
    spec.modelname = rs.name
    spec.compiler.fusestatic = False
    spec.compiler.discardvisual = True
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE

    base = spec.body(rs.base_link)
    mass = base.mass if base.mass > 0 else 1e-9
    base.mass = mass
    base.fullinertia = [mass, mass, mass, 0.0, 0.0, 0.0]
    base.add_freejoint(name="root")

    for geom in spec.geoms:
        geom.contype = ROBOT_CONTYPE
        geom.conaffinity = WORLD_CONTYPE
        geom.condim = 3

    for link in rs.non_colliding_links:
        for geom in spec.body(link).geoms:
            geom.contype = 0
            geom.conaffinity = 0
    sphere = rs.foot_contact()
    for leg in rs.legs:
        foot = spec.body(rs.foot_link(leg))
        spheres = [g for g in foot.geoms if g.type == mujoco.mjtGeom.mjGEOM_SPHERE]
        if len(spheres) != 1:
            raise ValueError(f"{rs.foot_link(leg)} of {rs.name} has {len(spheres)} collision spheres; expected one")
        for g in foot.geoms:  # the sphere must be the foot's only contact (point-foot model)
            if g.type != mujoco.mjtGeom.mjGEOM_SPHERE:
                g.contype = 0
                g.conaffinity = 0
        geom = spheres[0]
        geom.name = f"{leg}_foot"
        foot.add_site(name=f"{leg}_FOOT", pos=[0.0, 0.0, 0.0], size=[0.005, 0, 0])  # the foot frame (a site name)
        foot.add_site(name=f"{leg}_FOOT_CENTER", pos=list(sphere.center_in_foot_frame), size=[0.005, 0, 0])

    # One motor per joint, in MuJoCo's joint order (conventions.py permutes to the controller's order).
    for joint in spec.joints:
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        act = spec.add_actuator(name=joint.name, target=joint.name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_motor()
        act.ctrllimited = True
        act.ctrlrange = [-limit, limit]
        act.forcelimited = True
        act.forcerange = [-limit, limit]
    return spec
