"""The browser view for kinesthetic teaching: mirrored scene, TCP handle, buttons, wrist image.

Threading: viser runs the callbacks on its event loop. They only build a command and put it on
:attr:`TeachView.commands`; the simulation thread drains that queue and applies the commands.
The ``set_*``/``update_*`` methods are for the simulation thread; they only send to the browser.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable, Collection, Coroutine, Sequence
from typing import Any

import mujoco
import numpy as np
import viser

from pvp.errors import ArrayError, ConfigError
from workbench.commands import (
    DiscardCmd,
    GripperCmd,
    HandleCmd,
    RecordCmd,
    ResetCmd,
    StopSaveCmd,
    TeachCommand,
)
from workbench.scene_mirror import DEFAULT_GROUPS, SceneMirror
from workbench.server import server_on_loopback, stop_server

__all__ = ["TeachView", "server_on_loopback", "stop_server"]

logger = logging.getLogger(__name__)

WRIST_SHAPE = (128, 128, 3)
"""Shape of the wrist-camera image the panel shows (H, W, RGB), dtype uint8."""


def gripper_label(closed: bool) -> str:
    """Label of the gripper toggle button for a gripper state."""
    return "Gripper: closed" if closed else "Gripper: open"


class TeachView:
    """GUI for guiding the arm by a handle and recording demonstrations.

    Attributes:
        commands: Queue of :data:`~workbench.commands.TeachCommand` values, in click order.
        mirror: The mirrored MuJoCo scene.
        handle: The TCP transform-control gizmo.
        buttons: Button handles by role: "record", "stop_save", "discard", "gripper", "reset".
        plate_dropdown: Which plate Reset scene hands to the arm.
        slot_dropdown: The slot that plate stands in when Reset scene grasps it (a plate
            already there swaps places with it): the demo's place target.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        model: mujoco.MjModel,
        plates: Sequence[str],
        slots: Sequence[str],
        *,
        tcp_position: Sequence[float] = (0.4, 0.0, 0.4),
        tcp_wxyz: Sequence[float] = (0.0, 1.0, 0.0, 0.0),
        groups: Collection[int] = DEFAULT_GROUPS,
        handle_scale: float = 0.15,
        camera_position: Sequence[float] = (1.4, -1.2, 1.0),
    ) -> None:
        """Build the scene mirror and the GUI.

        Args:
            server: The viser server (see :func:`server_on_loopback`).
            model: The compiled MuJoCo model to mirror.
            plates: Plate names offered in the plate dropdown; at least one.
            slots: Slot names offered in the slot dropdown; at least one.
            tcp_position: Initial handle position (m), world frame.
            tcp_wxyz: Initial handle orientation (w, x, y, z). Default: gripper pointing down.
            groups: Geom groups the mirror draws.
            handle_scale: Size of the gizmo in metres.
            camera_position: Where a newly connected browser's camera starts (world frame);
                it looks at the initial handle position.

        Raises:
            ConfigError: If ``plates`` or ``slots`` is empty.
        """
        if not plates:
            raise ConfigError("TeachView needs at least one plate name; got an empty list")
        if not slots:
            raise ConfigError("TeachView needs at least one slot name; got an empty list")
        self._server = server
        self.commands: queue.Queue[TeachCommand] = queue.Queue()
        self._lock = threading.Lock()
        self._gripper_closed = False

        self.mirror = SceneMirror(server, model, root="/scene", groups=groups)
        self.handle = server.scene.add_transform_controls(
            "/teach/tcp",
            scale=handle_scale,
            position=np.asarray(tcp_position, dtype=float),
            wxyz=np.asarray(tcp_wxyz, dtype=float),
        )
        self.handle.on_update(self._on_handle)
        server.scene.set_up_direction("+z")  # MuJoCo's world is z-up
        server.initial_camera.position = np.asarray(camera_position, dtype=float)
        server.initial_camera.look_at = np.asarray(tcp_position, dtype=float)

        gui = server.gui
        self._status = gui.add_markdown("**Status:** ready")
        self.buttons: dict[str, viser.GuiButtonHandle] = {
            "record": gui.add_button("Record", color="red"),
            "stop_save": gui.add_button("Stop and save", color="green"),
            "discard": gui.add_button("Discard"),
            "gripper": gui.add_button(gripper_label(False)),
        }
        self.plate_dropdown = gui.add_dropdown("Plate", tuple(plates), initial_value=plates[0])
        self.slot_dropdown = gui.add_dropdown("Slot", tuple(slots), initial_value=slots[0])
        self.buttons["reset"] = gui.add_button("Reset scene")
        self._wrist = gui.add_image(np.zeros(WRIST_SHAPE, dtype=np.uint8), label="Wrist camera")

        # async callbacks run on viser's event loop in arrival order; plain `def` callbacks run
        # in a thread pool and could enqueue two quick clicks out of order.
        self.buttons["record"].on_click(self._make_simple(RecordCmd()))
        self.buttons["stop_save"].on_click(self._make_simple(StopSaveCmd()))
        self.buttons["discard"].on_click(self._make_simple(DiscardCmd()))
        self.buttons["gripper"].on_click(self._on_gripper)
        self.buttons["reset"].on_click(self._on_reset)

    # ---- callbacks (viser event loop): build a command, enqueue it, nothing else ----

    def _make_simple(
        self, command: TeachCommand
    ) -> Callable[[viser.GuiEvent], Coroutine[Any, Any, None]]:
        async def callback(_event: viser.GuiEvent) -> None:
            self.commands.put_nowait(command)

        return callback

    async def _on_gripper(self, _event: viser.GuiEvent) -> None:
        with self._lock:
            self._gripper_closed = not self._gripper_closed
            closed = self._gripper_closed
        self.buttons["gripper"].label = gripper_label(closed)
        self.commands.put_nowait(GripperCmd(closed=closed))

    async def _on_reset(self, _event: viser.GuiEvent) -> None:
        plate = str(self.plate_dropdown.value)
        slot = str(self.slot_dropdown.value)
        self.commands.put_nowait(ResetCmd(plate=plate, slot=slot))

    async def _on_handle(self, event: viser.TransformControlsEvent) -> None:
        position = tuple(float(v) for v in event.target.position)
        wxyz = tuple(float(v) for v in event.target.wxyz)
        self.commands.put_nowait(HandleCmd(position=position, wxyz=wxyz))

    # ---- simulation thread -> browser ----

    @property
    def gripper_closed(self) -> bool:
        """The gripper state the toggle button shows."""
        with self._lock:
            return self._gripper_closed

    def set_gripper_closed(self, closed: bool) -> None:
        """Show a gripper state set by the simulation (e.g. opened on reset); enqueues nothing.

        Args:
            closed: True if the gripper is closed.
        """
        with self._lock:
            self._gripper_closed = bool(closed)
        self.buttons["gripper"].label = gripper_label(bool(closed))

    def set_handle_pose(self, position: Sequence[float], wxyz: Sequence[float]) -> None:
        """Move the handle from the server side (e.g. snap it to the TCP after a reset).

        Does not fire the handle's callback, so it enqueues no :class:`HandleCmd`.

        Args:
            position: (3,) metres, world frame.
            wxyz: (4,) unit quaternion.
        """
        with self._server.atomic():
            self.handle.position = np.asarray(position, dtype=float)
            self.handle.wxyz = np.asarray(wxyz, dtype=float)

    def update_scene(self, xpos: np.ndarray, xquat: np.ndarray) -> None:
        """Pose the mirrored bodies; see :meth:`SceneMirror.update`.

        Args:
            xpos: (nbody, 3) copy of ``MjData.xpos``.
            xquat: (nbody, 4) copy of ``MjData.xquat``.
        """
        self.mirror.update(xpos, xquat)

    def set_wrist_image(self, image: np.ndarray) -> None:
        """Show a wrist-camera frame.

        Args:
            image: (128, 128, 3) uint8 RGB.

        Raises:
            ArrayError: If the image has another shape or dtype.
        """
        image = np.asarray(image)
        if image.shape != WRIST_SHAPE or image.dtype != np.uint8:
            raise ArrayError(
                f"wrist image must be {WRIST_SHAPE} uint8, got {image.shape} {image.dtype}"
            )
        self._wrist.image = image

    def set_status(self, text: str) -> None:
        """Replace the status line.

        Args:
            text: One line of plain text (markdown is rendered).
        """
        self._status.content = f"**Status:** {text}"
