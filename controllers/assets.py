"""Locate the ANYmal B URDF shipped by the ``example-robot-data`` PyPI package.

The package has no Python module: its files live under an install prefix (``cmeel.prefix``). We find
the URDF through the installed distribution's file list, so no path is hard-coded and nothing is
downloaded.
"""

from __future__ import annotations

import functools
import importlib.metadata
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

DISTRIBUTION = "example-robot-data"
URDF_SUFFIX = "anymal_b_simple_description/robots/anymal.urdf"


@functools.lru_cache(maxsize=1)
def anymal_urdf_path() -> Path:
    """Absolute path of ``anymal_b_simple_description/robots/anymal.urdf``.

    Raises:
        FileNotFoundError: if ``example-robot-data`` is not installed or lacks the URDF.
    """
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        raise FileNotFoundError(
            f"the '{DISTRIBUTION}' package is not installed; run `pip install {DISTRIBUTION}`"
        ) from None
    for f in dist.files or ():
        if str(f).replace("\\", "/").endswith(URDF_SUFFIX):
            path = Path(dist.locate_file(f)).resolve()
            if path.is_file():
                return path
    raise FileNotFoundError(f"'{DISTRIBUTION}' is installed but has no file ending in {URDF_SUFFIX}")


@dataclass(frozen=True)
class FootSphere:
    """Collision sphere of a foot as the URDF declares it.

    Attributes:
        center_in_foot_frame: sphere centre in the ``*_FOOT`` frame [m].
        radius: sphere radius [m].
    """

    center_in_foot_frame: tuple[float, float, float]
    radius: float


@functools.lru_cache(maxsize=1)
def foot_sphere(urdf_path: Path | None = None) -> FootSphere:
    """Read the foot collision sphere of ``LF_FOOT`` from the URDF (all four feet are identical)."""
    root = ET.parse(urdf_path or anymal_urdf_path()).getroot()
    link = root.find("link[@name='LF_FOOT']")
    if link is None:
        raise ValueError("URDF has no link 'LF_FOOT'")
    collision = link.find("collision")
    sphere = collision.find("geometry/sphere") if collision is not None else None
    if sphere is None:
        raise ValueError("URDF link 'LF_FOOT' has no collision sphere")
    origin = collision.find("origin")
    xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
    x, y, z = (float(v) for v in xyz.split())
    return FootSphere(center_in_foot_frame=(x, y, z), radius=float(sphere.get("radius")))
