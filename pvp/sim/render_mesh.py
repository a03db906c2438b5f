"""One render mesh per body built of many primitives: a software renderer pays per geom.

A plate is 49 primitives (rim capsules, band boxes, a core) and the rack 29. On the offscreen
renderer a frame's cost follows the number of geoms drawn far more than their triangles
(``benchmarks/sim_speed.py``), so each such body keeps its primitives for collisions, in a
group no camera draws, and gets one mesh per colour that repeats their surfaces for the
cameras and the browser view: no contacts, no mass.
"""

from __future__ import annotations

from collections import defaultdict

import mujoco
import numpy as np
import trimesh

COLLISION_GROUP = 3  # MuJoCo's renderer and the browser view draw groups 0-2 only
RENDER_GROUP = 0
CAPSULE_COUNT = (12, 6)  # sections around, segments per cap: the scene's numslices/numstacks
CYLINDER_SECTIONS = 24


def _pose(pos, quat) -> np.ndarray:
    out = np.eye(4)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(quat, dtype=float))
    out[:3, :3] = rot.reshape(3, 3)
    out[:3, 3] = pos
    return out


def _along(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A pose at the midpoint of a-b with its z axis along a -> b."""
    z = (b - a) / np.linalg.norm(b - a)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    out = np.eye(4)
    out[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    out[:3, 3] = (a + b) / 2
    return out


def _axis_and_length(geom: mujoco.MjsGeom) -> tuple[np.ndarray, float]:
    """The geom's frame (z along its axis) and its axis length, from ``fromto`` if set."""
    ends = np.asarray(geom.fromto, dtype=float)
    if np.all(np.isfinite(ends)):
        a, b = ends[:3], ends[3:]
        return _along(a, b), float(np.linalg.norm(b - a))
    return _pose(geom.pos, geom.quat), 2.0 * float(geom.size[1])


def primitive_trimesh(geom: mujoco.MjsGeom) -> trimesh.Trimesh | None:
    """The surface of a capsule, box or cylinder in its body's frame; None for other types."""
    kind, size = geom.type, np.asarray(geom.size, dtype=float)
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        mesh = trimesh.creation.box(extents=2.0 * size[:3])
        mesh.apply_transform(_pose(geom.pos, geom.quat))
        return mesh
    if kind not in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
        return None
    frame, length = _axis_and_length(geom)
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        mesh = trimesh.creation.capsule(height=length, radius=size[0], count=list(CAPSULE_COUNT))
    else:
        mesh = trimesh.creation.cylinder(radius=size[0], height=length, sections=CYLINDER_SECTIONS)
    mesh.apply_transform(frame)
    return mesh


def merge_for_rendering(spec: mujoco.MjSpec, body: mujoco.MjsBody) -> int:
    """Move ``body``'s capsules, boxes and cylinders to the collision group and add one
    render mesh per colour in their place; returns the number of render meshes added."""
    by_colour: dict[tuple[float, ...], list[trimesh.Trimesh]] = defaultdict(list)
    for geom in body.geoms:
        mesh = primitive_trimesh(geom)
        if mesh is None or geom.group != RENDER_GROUP:
            continue
        by_colour[tuple(float(c) for c in geom.rgba)].append(mesh)
        geom.group = COLLISION_GROUP
    for k, (rgba, parts) in enumerate(by_colour.items()):
        merged = trimesh.util.concatenate(parts)
        name = f"{body.name}_render{k}"
        spec.add_mesh(
            name=name,
            uservert=merged.vertices.ravel().tolist(),
            userface=merged.faces.ravel().tolist(),
            # The parts overlap and are not one closed surface: a shell's inertia is defined.
            inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL,
        )
        body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=name,
            contype=0,
            conaffinity=0,
            group=RENDER_GROUP,
            mass=0.0,
            rgba=list(rgba),
        )
    return len(by_colour)
