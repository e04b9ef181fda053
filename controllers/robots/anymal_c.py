"""ANYmal C (``anymal_c_simple_description``): the same joint and leg names as ANYmal B, 52 kg, 80 N·m drives."""

from controllers.robots.spec import RobotSpec

ANYMAL_C = RobotSpec(
    name="anymal_c",
    urdf_suffix="anymal_c_simple_description/urdf/anymal.urdf",
    # The posture rule of ANYmal B's: knees inwards, each foot's contact point straight below its HFE axis,
    # the hip-to-foot distance 82 % of the straight leg's (as ANYmal B's 0.48 m stance); solved from the URDF's
    # kinematics, it stands the base 0.519 m above the ground.
    nominal_joint_positions={
        "LF": (0.0, 0.701, -1.026),
        "LH": (0.0, -0.701, 1.026),
        "RF": (0.0, 0.701, -1.026),
        "RH": (0.0, -0.701, 1.026),
    },
    standing_height_m=0.519,
    torque_limit_Nm=80.0,  # the URDF's effort limit (ANYmal C's drives)
    # Its foot links carry the adapter cylinder besides the sphere (never collides: see RobotSpec); four
    # camera links and the hatch have URDF inertias that fail the triangle inequality.
    repair_inertias=True,
)
