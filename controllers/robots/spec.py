"""``RobotSpec``: everything robot-specific, in one frozen record per robot (one file per robot beside this one).

A spec names the URDF inside the ``example-robot-data`` package, the legs and their joints in the controller's
(Pinocchio's) order, the foot frames, the nominal standing posture and height, the motor torque limit, and
which URDF collision geoms the simulation keeps. The foot's contact geometry (sphere radius and centre) is
read from the URDF itself, never typed in. Every other module sizes itself from a spec (nq, nv, legs).

Gains (one rule, :func:`scaled_torso_and_swing_gains`): the controller's impedance gains are the paper-sized
ANYmal B defaults times m / m_B, the robot's total mass over ANYmal B's. For a robot of similar shape this keeps
the torso's and feet's natural frequencies √(K/m) and damping ratios D/(2√(K m)) — so the same response — and
gives disturbance estimates Kd·e of the same accuracy. Acceleration-level gains (the HQP's) are mass-free and
stay as they are.
"""

from __future__ import annotations

import functools
import importlib.metadata
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

DISTRIBUTION = "example-robot-data"

ANYMAL_B_MASS_KG = 30.475397462000007
"""Total mass of ANYmal B's URDF (Pinocchio) [kg]: the reference of the gain rule."""


@dataclass(frozen=True)
class FootContact:
    """A foot's collision sphere as the URDF declares it.

    Attributes:
        center_in_foot_frame: sphere centre in the foot frame [m].
        radius: sphere radius [m].
    """

    center_in_foot_frame: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class RobotSpec:
    """One robot of ``example-robot-data``.

    Attributes:
        name: the robot's id (``gym.make(..., robot=name)``, ``quad-eval --robot``).
        urdf_suffix: the URDF's path inside the package's ``robots/`` folder.
        legs: leg names in the controller's order (Pinocchio's joint order).
        joints_per_leg: joint names per leg (``{leg}_{joint}``), proximal first.
        foot_frame: the foot frame's name pattern (``{leg}`` is replaced).
        base_link: the floating base's link; torso_body: the link whose inertia is the torso's (pushes act at
            its centre of mass in the simulation).
        nominal_joint_positions: standing posture per leg (HAA, HFE, KFE) [rad].
        standing_height_m: base-origin height above flat ground in the nominal posture [m].
        torque_limit_Nm: motor torque limit [N·m].
        non_colliding_links: links whose collision geoms never collide (besides the foot link's non-sphere geoms,
            which never do: the foot's sphere is its only contact).
        repair_inertias: give links whose URDF inertia is not physical (fails the triangle inequality) their
            diagonal, in both engines (MuJoCo refuses them; Pinocchio would take them as they are).
    """

    name: str
    urdf_suffix: str
    legs: tuple[str, ...] = ("LF", "LH", "RF", "RH")
    joints_per_leg: tuple[str, ...] = ("HAA", "HFE", "KFE")
    foot_frame: str = "{leg}_FOOT"
    base_link: str = "base"
    torso_body: str = "base_inertia"
    nominal_joint_positions: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    standing_height_m: float = 0.48
    torque_limit_Nm: float = 40.0
    non_colliding_links: tuple[str, ...] = ()
    repair_inertias: bool = False

    def __post_init__(self) -> None:
        if sorted(self.nominal_joint_positions) != sorted(self.legs):
            raise ValueError(f"robot {self.name!r}: nominal_joint_positions must give every leg of {self.legs}")
        if not (math.isfinite(self.torque_limit_Nm) and self.torque_limit_Nm > 0):
            raise ValueError(f"robot {self.name!r}: torque_limit_Nm must be > 0, got {self.torque_limit_Nm}")
        if not 0.1 < self.standing_height_m < 2.0:
            raise ValueError(f"robot {self.name!r}: standing_height_m must be in (0.1, 2) m, got {self.standing_height_m}")

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The actuated joints in the controller's order."""
        return tuple(f"{leg}_{j}" for leg in self.legs for j in self.joints_per_leg)

    @property
    def n_joints(self) -> int:
        return len(self.legs) * len(self.joints_per_leg)

    @property
    def nq(self) -> int:
        """Configuration size: base position (3), quaternion (4), joints."""
        return 7 + self.n_joints

    @property
    def nv(self) -> int:
        """Velocity size: base twist (6), joints."""
        return 6 + self.n_joints

    def foot_link(self, leg: str) -> str:
        return self.foot_frame.format(leg=leg)

    def nominal_joint_vector(self) -> list[float]:
        """The nominal joint positions [rad] in :attr:`joint_names` order."""
        return [a for leg in self.legs for a in self.nominal_joint_positions[leg]]

    def urdf_path(self) -> Path:
        """Absolute path of the URDF in the installed ``example-robot-data`` (FileNotFoundError if absent)."""
        return _urdf_path(self.urdf_suffix)

    def urdf_text(self) -> str:
        """The URDF both engines load: the file as it is, or with its non-physical inertias repaired
        (:attr:`repair_inertias`)."""
        return _urdf_text(self.urdf_suffix, self.repair_inertias)

    def foot_contact(self) -> FootContact:
        """The foot's collision sphere, read from the URDF (every foot must carry the same one)."""
        return foot_contact(self.urdf_text(), tuple(self.foot_link(leg) for leg in self.legs))


@functools.lru_cache(maxsize=8)
def _urdf_path(suffix: str) -> Path:
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        raise FileNotFoundError(
            f"the '{DISTRIBUTION}' package is not installed; run `pip install {DISTRIBUTION}`"
        ) from None
    for f in dist.files or ():
        if str(f).replace("\\", "/").endswith(suffix):
            path = Path(dist.locate_file(f)).resolve()
            if path.is_file():
                return path
    raise FileNotFoundError(f"'{DISTRIBUTION}' is installed but has no file ending in {suffix}")


def _is_physical(I: np.ndarray) -> bool:
    w = np.linalg.eigvalsh(I)
    return bool(w[0] > 0 and w[0] + w[1] >= w[2])


@functools.lru_cache(maxsize=8)
def _urdf_text(suffix: str, repair: bool) -> str:
    text = _urdf_path(suffix).read_text()
    if not repair:
        return text
    root = ET.fromstring(text)
    for link in root.findall("link"):
        inertia = link.find("inertial/inertia")
        mass = link.find("inertial/mass")
        if inertia is None or mass is None or float(mass.get("value")) <= 0:
            continue
        a = {k: float(inertia.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        I = np.array([[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]], [a["ixz"], a["iyz"], a["izz"]]])
        if not _is_physical(I):
            for k in ("ixy", "ixz", "iyz"):
                inertia.set(k, "0")
    return ET.tostring(root, encoding="unicode")


def foot_contact(urdf_text: str, foot_links: tuple[str, ...]) -> FootContact:
    """The collision sphere of the foot links (all identical), from the URDF text."""
    root = ET.fromstring(urdf_text)
    spheres = []
    for name in foot_links:
        link = root.find(f"link[@name='{name}']")
        if link is None:
            raise ValueError(f"the URDF has no link {name!r}")
        found = None
        for collision in link.findall("collision"):
            sphere = collision.find("geometry/sphere")
            if sphere is not None:
                origin = collision.find("origin")
                xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
                found = (tuple(float(v) for v in xyz.split()), float(sphere.get("radius")))
                break
        if found is None:
            raise ValueError(f"URDF link {name!r} has no collision sphere (the foot's contact)")
        spheres.append(found)
    if any(s != spheres[0] for s in spheres):
        raise ValueError(f"the feet {foot_links} carry different spheres: {spheres}")
    return FootContact(center_in_foot_frame=spheres[0][0], radius=spheres[0][1])


def gain_scale(mass_kg: float) -> float:
    """The gain rule's factor m / m_B (see the module docstring)."""
    if not (math.isfinite(mass_kg) and mass_kg > 0):
        raise ValueError(f"mass must be a finite number > 0 kg, got {mass_kg}")
    return mass_kg / ANYMAL_B_MASS_KG
