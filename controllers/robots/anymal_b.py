"""ANYmal B (``anymal_b_simple_description``): the paper's robot and the project's default."""

from controllers.robots.spec import RobotSpec

ANYMAL_B = RobotSpec(
    name="anymal_b",
    urdf_suffix="anymal_b_simple_description/robots/anymal.urdf",
    # Knees inwards ("X" stance), each foot's contact point straight below its HFE axis with the base 0.48 m
    # above the ground (solved from the URDF's kinematics). Feet under the hips leave the legs the same reach
    # forwards and backwards when walking; the common (±0.4, ∓0.8) posture puts the feet 12 cm outside the
    # hips and the front legs near full extension at long steps (measured: Λc grows and the QP saturates the
    # torques at touchdown).
    nominal_joint_positions={
        "LF": (0.0, 0.743, -0.988),
        "LH": (0.0, -0.743, 0.988),
        "RF": (0.0, 0.743, -0.988),
        "RH": (0.0, -0.743, 0.988),
    },
    standing_height_m=0.48,
    # ANYdrive-like peak torque, as the MuJoCo Menagerie's ANYmal B (the URDF says 80).
    torque_limit_Nm=40.0,
    # The adapter cylinder ends at the foot frame and reaches the ground beside the foot sphere.
    non_colliding_links=("LF_ADAPTER", "LH_ADAPTER", "RF_ADAPTER", "RH_ADAPTER"),
)
