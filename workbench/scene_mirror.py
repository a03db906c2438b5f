"""Mirror a MuJoCo model's visible geometry into a viser scene.

Each body that has visible geoms becomes one viser frame; its geoms are meshes parented to that
frame at their fixed body-local poses. A frame update then sets one pose per body. The mirror
never touches ``MjData``: the simulation thread copies ``xpos``/``xquat`` and hands them over.
"""

from __future__ import annotations

import logging
from collections.abc import Collection

import mujoco
import numpy as np
import trimesh
import viser

from pvp.errors import ArrayError

logger = logging.getLogger(__name__)

DEFAULT_GROUPS: frozenset[int] = frozenset({0, 1, 2})
"""Geom groups MuJoCo's viewer shows by default; 3+ usually hold collision-only copies."""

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


class SceneMirror:
    """Viser copy of a MuJoCo model's visible geoms, posed per body.

    Attributes:
        body_frames: Body id -> viser frame handle, for bodies with at least one drawn geom.
        geom_nodes: Geom id -> viser mesh handle, for every drawn geom.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        model: mujoco.MjModel,
        root: str = "/scene",
        *,
        groups: Collection[int] = DEFAULT_GROUPS,
        plane_half_extent: float = 2.0,
        material: str = "toon3",
    ) -> None:
        """Create every drawn geom once.

        Args:
            server: The viser server to draw into.
            model: The compiled MuJoCo model; only read here, never kept mutable.
            root: Scene-tree path under which the mirror's nodes live.
            groups: Geom groups to draw; geoms in other groups (e.g. collision copies in
                group 3) are skipped.
            plane_half_extent: Half side in metres of the square drawn for an infinite plane.
            material: Viser material. "toon3" because "standard" stalls software-rendered
                pages (SwiftShader) for seconds on first draw.
        """
        self._server = server
        self._root = root.rstrip("/")
        self._nbody = int(model.nbody)
        self.body_frames: dict[int, viser.FrameHandle] = {}
        self.geom_nodes: dict[int, viser.MeshHandle] = {}
        # Last pose sent per body, so static bodies cost nothing per frame.
        self._last_pos = np.full((self._nbody, 3), np.nan)
        self._last_quat = np.full((self._nbody, 4), np.nan)
        group_set = frozenset(int(g) for g in groups)

        skipped = 0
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
            body_id = int(model.geom_bodyid[geom_id])
            frame = self._body_frame(model, body_id)
            is_plane = int(model.geom_type[geom_id]) == mujoco.mjtGeom.mjGEOM_PLANE
            self.geom_nodes[geom_id] = server.scene.add_mesh_simple(
                f"{frame.name}/g{geom_id}",
                vertices=np.asarray(mesh.vertices, dtype=np.float32),
                faces=np.asarray(mesh.faces, dtype=np.uint32),
                color=tuple(int(round(255 * c)) for c in rgba[:3]),
                opacity=float(rgba[3]) if rgba[3] < 1.0 else None,
                material=material,
                flat_shading=int(model.geom_type[geom_id]) == mujoco.mjtGeom.mjGEOM_BOX,
                side="double" if is_plane else "front",
                cast_shadow=False,
                receive_shadow=False,
                position=np.array(model.geom_pos[geom_id], dtype=float),
                wxyz=np.array(model.geom_quat[geom_id], dtype=float),
            )
        # Start at the model's rest pose (qpos0) rather than with every body at the origin; a
        # scratch MjData of our own, not the simulation's.
        rest = mujoco.MjData(model)
        mujoco.mj_kinematics(model, rest)
        self.update(rest.xpos.copy(), rest.xquat.copy())
        if skipped:
            logger.info("scene mirror: skipped %d geoms of undrawn types (hfield/sdf)", skipped)
        logger.debug(
            "scene mirror: %d geoms on %d bodies", len(self.geom_nodes), len(self.body_frames)
        )

    def _body_frame(self, model: mujoco.MjModel, body_id: int) -> viser.FrameHandle:
        frame = self.body_frames.get(body_id)
        if frame is None:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body_id) or ""
            label = name.replace("/", "_").replace(" ", "_")
            frame = self._server.scene.add_frame(
                f"{self._root}/b{body_id}{'_' + label if label else ''}", show_axes=False
            )
            self.body_frames[body_id] = frame
        return frame

    def update(self, xpos: np.ndarray, xquat: np.ndarray) -> None:
        """Pose every mirrored body.

        Args:
            xpos: Body positions in the world frame, shape (nbody, 3), copied from
                ``MjData.xpos``.
            xquat: Body orientations (w, x, y, z), shape (nbody, 4), copied from
                ``MjData.xquat``.

        Raises:
            ArrayError: If the arrays do not have the model's shapes.
        """
        xpos = np.asarray(xpos, dtype=float)
        xquat = np.asarray(xquat, dtype=float)
        if xpos.shape != (self._nbody, 3) or xquat.shape != (self._nbody, 4):
            raise ArrayError(
                f"expected xpos ({self._nbody}, 3) and xquat ({self._nbody}, 4), "
                f"got {xpos.shape} and {xquat.shape}"
            )
        # atomic(): the browser applies the whole frame at once instead of body by body.
        with self._server.atomic():
            for body_id, frame in self.body_frames.items():
                pos, quat = xpos[body_id], xquat[body_id]
                if np.array_equal(pos, self._last_pos[body_id]) and np.array_equal(
                    quat, self._last_quat[body_id]
                ):
                    continue
                frame.position = pos
                frame.wxyz = quat
                self._last_pos[body_id] = pos
                self._last_quat[body_id] = quat
