"""Mirror a MuJoCo model's visible geometry into a viser scene.

Each body that has visible geoms becomes one viser frame; its geoms are meshes parented to that
frame at their fixed body-local poses. A frame update then sets one pose per body. The mirror
never touches ``MjData``: the simulation thread copies ``xpos``/``xquat`` and hands them over.
"""

from __future__ import annotations

import logging
from collections.abc import Collection

import numpy as np
import viser

from pvp.errors import ArrayError
from pvp.sim.visual import MjModel, body_count, body_name, rest_poses, visual_geoms

logger = logging.getLogger(__name__)

DEFAULT_GROUPS: frozenset[int] = frozenset({0, 1, 2})
"""Geom groups MuJoCo's viewer shows by default; 3+ usually hold collision-only copies."""


class SceneMirror:
    """Viser copy of a MuJoCo model's visible geoms, posed per body.

    Attributes:
        body_frames: Body id -> viser frame handle, for bodies with at least one drawn geom.
        geom_nodes: Geom id -> viser mesh handle, for every drawn geom.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        model: MjModel,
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
        self._nbody = body_count(model)
        self.body_frames: dict[int, viser.FrameHandle] = {}
        self.geom_nodes: dict[int, viser.MeshHandle] = {}
        # Last pose sent per body, so static bodies cost nothing per frame.
        self._last_pos = np.full((self._nbody, 3), np.nan)
        self._last_quat = np.full((self._nbody, 4), np.nan)
        geoms, skipped = visual_geoms(model, groups, plane_half_extent)
        for geom in geoms:
            frame = self._body_frame(model, geom.body_id)
            self.geom_nodes[geom.geom_id] = server.scene.add_mesh_simple(
                f"{frame.name}/g{geom.geom_id}",
                vertices=np.asarray(geom.mesh.vertices, dtype=np.float32),
                faces=np.asarray(geom.mesh.faces, dtype=np.uint32),
                color=tuple(int(round(255 * c)) for c in geom.rgba[:3]),
                opacity=float(geom.rgba[3]) if geom.rgba[3] < 1.0 else None,
                material=material,
                flat_shading=geom.box,
                side="double" if geom.plane else "front",
                cast_shadow=False,
                receive_shadow=False,
                position=geom.pos,
                wxyz=geom.quat,
            )
        # Start at the model's rest pose (qpos0) rather than with every body at the origin.
        self.update(*rest_poses(model))
        if skipped:
            logger.info("scene mirror: skipped %d geoms of undrawn types (hfield/sdf)", skipped)
        logger.debug(
            "scene mirror: %d geoms on %d bodies", len(self.geom_nodes), len(self.body_frames)
        )

    def _body_frame(self, model: MjModel, body_id: int) -> viser.FrameHandle:
        frame = self.body_frames.get(body_id)
        if frame is None:
            name = body_name(model, body_id)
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
