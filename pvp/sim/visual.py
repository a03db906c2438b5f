"""A model's visible geometry, read for drawing elsewhere (the browser's scene mirror).

Each drawn geom comes out as a triangle mesh in its own frame, its colour as MuJoCo's renderer
picks it, and its fixed pose on its body, so a view can draw the scene without MuJoCo.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh

MjModel = mujoco.MjModel  # the compiled model views are handed and pass back here unread

_DEFAULT_GEOM_RGBA = np.array([0.5, 0.5, 0.5, 1.0])
_CURVED_SUBDIVISIONS = 2  # icosphere level: 320 faces, enough for a sketch view


def geom_rgba(model: mujoco.MjModel, geom_id: int) -> np.ndarray:
    """Colour of a geom as MuJoCo's renderer picks it.

    Args:
        model: The compiled model.
        geom_id: Index of the geom.

    Returns:
        RGBA in [0, 1], shape (4,). The material's colour wins when the geom has a material and
        its own rgba is left at MuJoCo's default.
    """
    rgba = np.array(model.geom_rgba[geom_id], dtype=float)
    mat_id = int(model.geom_matid[geom_id])
    if mat_id >= 0 and np.allclose(rgba, _DEFAULT_GEOM_RGBA):
        rgba = np.array(model.mat_rgba[mat_id], dtype=float)
    return rgba


def geom_trimesh(
    model: mujoco.MjModel, geom_id: int, plane_half_extent: float = 2.0
) -> trimesh.Trimesh | None:
    """Triangle mesh of a geom in its own frame.

    Args:
        model: The compiled model.
        geom_id: Index of the geom.
        plane_half_extent: Half side (m) used for an infinite plane (size 0).

    Returns:
        The mesh, or None for geom types the mirror does not draw (height fields, SDFs).
    """
    gtype = int(model.geom_type[geom_id])
    size = model.geom_size[geom_id]
    gt = mujoco.mjtGeom
    if gtype == gt.mjGEOM_BOX:
        return trimesh.creation.box(extents=2.0 * size)
    if gtype == gt.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=_CURVED_SUBDIVISIONS, radius=size[0])
    if gtype == gt.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=_CURVED_SUBDIVISIONS, radius=1.0)
        mesh.apply_scale(size[:3])
        return mesh
    if gtype == gt.mjGEOM_CAPSULE:
        # MuJoCo: size = (radius, half-length of the cylinder part), axis along local z.
        return trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=[16, 16])
    if gtype == gt.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=24)
    if gtype == gt.mjGEOM_PLANE:
        hx = size[0] if size[0] > 0 else plane_half_extent
        hy = size[1] if size[1] > 0 else plane_half_extent
        vertices = np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
        faces = np.array([[0, 1, 2], [0, 2, 3]])
        return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    if gtype == gt.mjGEOM_MESH:
        mesh_id = int(model.geom_dataid[geom_id])
        v0, nv = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
        f0, nf = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
        vertices = np.array(model.mesh_vert[v0 : v0 + nv], dtype=float)  # (nv, 3), geom frame
        faces = np.array(model.mesh_face[f0 : f0 + nf], dtype=np.int64)  # (nf, 3), mesh-local
        return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    return None


@dataclass(frozen=True)
class VisualGeom:
    """One geom to draw: its mesh in its own frame, colour, and pose on its body.

    Attributes:
        geom_id: The geom's index in the model.
        body_id: The body it is fixed to.
        mesh: Its triangle mesh, geom frame.
        rgba: Its colour in [0, 1] (4,).
        pos: Its position on the body (3,).
        quat: Its orientation on the body (w, x, y, z) (4,).
        plane: Whether it is a plane (seen from both sides).
        box: Whether it is a box (flat shading shows its faces).
    """

    geom_id: int
    body_id: int
    mesh: trimesh.Trimesh
    rgba: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    plane: bool
    box: bool


def visual_geoms(
    model: mujoco.MjModel, groups: Collection[int], plane_half_extent: float = 2.0
) -> tuple[list[VisualGeom], int]:
    """The visible geoms of ``groups`` (alpha above zero), and how many of undrawn types
    (height fields, SDFs) were skipped."""
    group_set = frozenset(int(g) for g in groups)
    out, skipped = [], 0
    for geom_id in range(model.ngeom):
        if int(model.geom_group[geom_id]) not in group_set:
            continue
        rgba = geom_rgba(model, geom_id)
        if rgba[3] <= 0.0:
            continue
        mesh = geom_trimesh(model, geom_id, plane_half_extent)
        if mesh is None:
            skipped += 1
            continue
        gtype = int(model.geom_type[geom_id])
        pos = np.array(model.geom_pos[geom_id], dtype=float)
        quat = np.array(model.geom_quat[geom_id], dtype=float)
        body = int(model.geom_bodyid[geom_id])
        plane, box = gtype == mujoco.mjtGeom.mjGEOM_PLANE, gtype == mujoco.mjtGeom.mjGEOM_BOX
        out.append(VisualGeom(geom_id, body, mesh, rgba, pos, quat, plane, box))
    return out, skipped


def body_count(model: mujoco.MjModel) -> int:
    """How many bodies the model has (the world body included)."""
    return int(model.nbody)


def body_name(model: mujoco.MjModel, body_id: int) -> str:
    """A body's name ("" when it has none)."""
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body_id) or ""


def rest_poses(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Every body's position (nbody, 3) and orientation (nbody, 4) at the model's rest pose
    (``qpos0``), from a scratch ``MjData`` of its own."""
    rest = mujoco.MjData(model)
    mujoco.mj_kinematics(model, rest)
    return rest.xpos.copy(), rest.xquat.copy()
