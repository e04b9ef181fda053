"""One contact per foot sphere on a height field: ``mj_step``'s stages with the duplicates MuJoCo's prisms make
left out of the constraint problem.

MuJoCo collides a geom with a height field prism by prism (each grid cell is two triangular prisms). A foot sphere
resting near an edge between two triangles touches both, so it gets two or three near-coincident contacts whose
normals differ by the triangles' relative tilt (3–4° on the ±3 cm terrain). The floor gives the same sphere one.
The duplicates double the contacts of a standing robot (3.8 → 8.0) and, with the scene's friction model (elliptic
cones, ``impratio`` 100, no-slip iterations), nearly triple ``mj_step``'s time. A sphere on a smooth surface touches
it at one point, so one contact per sphere–height-field pair, the deepest, is the faithful one; MuJoCo's own
accelerated pipelines (MJX, MuJoCo Warp) likewise cull a height field's contacts per geom pair.

:func:`step_merging_sphere_contacts` runs the stages of ``mj_step`` (MuJoCo 4.0's order, implicit-fast or Euler
integrator) and, between collision detection and making the constraints, marks every contact of a sphere with a
height field but its deepest as excluded (``mjContact.exclude`` = 1, as MuJoCo marks a contact in its margin gap:
it stays in ``data.contact`` and gets no constraint rows, ``efc_address`` −1). With nothing to merge it is
``mj_step`` bit for bit (tested over hundreds of contact-rich steps, so a MuJoCo whose pipeline order changed fails
the test rather than drifting). Other geoms (shanks, the base box) keep all their contacts: a capsule or a box can
rest on a height field along a line or a face.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numba import njit

SPHERE, HFIELD = 1, 2
"""The geom kinds :func:`geom_kinds` marks (every other geom is 0)."""


def geom_kinds(model: mujoco.MjModel) -> np.ndarray | None:
    """Per geom: :data:`SPHERE`, :data:`HFIELD` or 0 (int8); None when the model has no height field."""
    types = np.asarray(model.geom_type)
    if not (types == mujoco.mjtGeom.mjGEOM_HFIELD).any():
        return None
    kinds = np.zeros(model.ngeom, dtype=np.int8)
    kinds[types == mujoco.mjtGeom.mjGEOM_SPHERE] = SPHERE
    kinds[types == mujoco.mjtGeom.mjGEOM_HFIELD] = HFIELD
    return kinds


@njit(cache=True)
def exclude_duplicate_sphere_contacts(geom, dist, exclude, kinds) -> int:
    """Of the contacts (``geom`` n×2, ``dist`` n [m], ``exclude`` n, written in place) between one sphere and one
    height field, keep the deepest (smallest ``dist``; the first of equals) and set ``exclude`` = 1 on the others.
    ``kinds``: :func:`geom_kinds`. Returns how many were excluded."""
    n = geom.shape[0]
    excluded = 0
    for i in range(n):
        if exclude[i] != 0:
            continue
        a, b = geom[i, 0], geom[i, 1]
        if kinds[a] + kinds[b] != SPHERE + HFIELD or kinds[a] == kinds[b]:
            continue
        for j in range(i + 1, n):  # the same pair later in the list: keep the deeper of i and j
            if exclude[j] != 0 or not ((geom[j, 0] == a and geom[j, 1] == b) or (geom[j, 0] == b and geom[j, 1] == a)):
                continue
            if dist[j] < dist[i]:
                exclude[i] = 1
                excluded += 1
                break
            exclude[j] = 1
            excluded += 1
    return excluded


def step_merging_sphere_contacts(model: mujoco.MjModel, data: mujoco.MjData, nstep: int, kinds: np.ndarray) -> None:
    """``mj_step(model, data, nstep)`` with one contact per sphere–height-field pair (see the module docstring).
    ``kinds``: :func:`geom_kinds` of ``model``."""
    integrate = mujoco.mj_implicit if model.opt.integrator in (mujoco.mjtIntegrator.mjINT_IMPLICIT,
                                                              mujoco.mjtIntegrator.mjINT_IMPLICITFAST) else None
    if integrate is None and model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        raise ValueError(f"step_merging_sphere_contacts supports the Euler and implicit integrators, got "
                         f"{mujoco.mjtIntegrator(model.opt.integrator).name}")
    integrate = integrate or mujoco.mj_Euler
    m, d = model, data
    for _ in range(nstep):
        mujoco.mj_checkPos(m, d)
        mujoco.mj_checkVel(m, d)
        # mj_fwdPosition, with the merge between collision and the constraints
        mujoco.mj_fwdKinematics(m, d)
        mujoco.mj_makeM(m, d)
        mujoco.mj_factorM(m, d)
        mujoco.mj_collision(m, d)
        if d.ncon > 1:
            c = d.contact
            exclude_duplicate_sphere_contacts(c.geom, c.dist, c.exclude, kinds)
        mujoco.mj_makeConstraint(m, d)
        mujoco.mj_island(m, d)
        mujoco.mj_projectConstraint(m, d)
        mujoco.mj_transmission(m, d)
        mujoco.mj_sensorPos(m, d)
        # the rest of mj_forward (energy is not enabled in these scenes)
        mujoco.mj_forwardSkip(m, d, mujoco.mjtStage.mjSTAGE_POS, 0)
        mujoco.mj_checkAcc(m, d)
        integrate(m, d)
