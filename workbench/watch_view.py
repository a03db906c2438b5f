"""A browser view that watches autonomous PvP collection: the mirrored scene, status, wrist.

The collection loop owns MjData; a periodic hook on its robot (sim time) copies the body
poses and hands them to :meth:`WatchView.update_scene`, which only sends them to the browser.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import viser

from pvp.sim.visual import MjModel
from workbench.scene_mirror import SceneMirror

MIRROR_HZ = 20.0  # body poses sent to the browser, in sim time
WRIST_HZ = 2.0  # wrist frames: each costs a render on the simulation thread


class WatchView:
    """Scene mirror, a status line and the wrist camera, without any controls."""

    def __init__(
        self,
        server: viser.ViserServer,
        model: MjModel,
        camera_position: Sequence[float] = (1.4, -1.2, 1.0),
        look_at: Sequence[float] = (0.5, 0.0, 0.2),
    ) -> None:
        self.mirror = SceneMirror(server, model, root="/scene")
        server.scene.set_up_direction("+z")
        server.initial_camera.position = np.asarray(camera_position, dtype=float)
        server.initial_camera.look_at = np.asarray(look_at, dtype=float)
        self._status = server.gui.add_markdown("**PvP collection:** starting")
        self._wrist = server.gui.add_image(np.zeros((128, 128, 3), np.uint8), label="Wrist camera")

    def update_scene(self, xpos: np.ndarray, xquat: np.ndarray) -> None:
        """Move the mirrored bodies (arrays copied by the simulation thread)."""
        self.mirror.update(xpos, xquat)

    def set_status(self, text: str) -> None:
        """Replace the status line (markdown)."""
        self._status.content = f"**PvP collection:** {text}"

    def set_wrist_image(self, image: np.ndarray) -> None:
        """Show a wrist-camera frame (H, W, 3) uint8."""
        self._wrist.image = image


def attach(view: WatchView, bundle) -> None:
    """Feed ``view`` from a :class:`~pvp.collection.bundle.SimBundle`'s simulation thread."""
    data = bundle.scene.data

    def mirror(_t: float) -> None:
        view.update_scene(data.xpos.copy(), data.xquat.copy())

    def wrist(_t: float) -> None:
        view.set_wrist_image(bundle.wrist.rgb())

    bundle.world.every(MIRROR_HZ, mirror)
    bundle.world.every(WRIST_HZ, wrist)
