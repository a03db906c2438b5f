"""The browser view for kinesthetic teaching: mirrored scene, TCP handle, buttons, wrist image.

Threading: viser runs the callbacks on its event loop. They only build a command and put it on
:attr:`TeachView.commands`; the simulation thread drains that queue and applies the commands.
The ``set_*``/``update_*`` methods are for the simulation thread; they only send to the browser.

One browser steers: the first to connect (or, when none does, the first to act). The others
watch: their clicks and drags are ignored with a notice, until one presses Take control. When
the steering browser goes away, the longest connected of the others steers.

The handle floats :data:`HANDLE_OFFSET` above the TCP, drawn over the scene, so that it is
never inside the held plate; it has arrows and rings but no plane handles (a drag meant for
one axis used to catch a plane). Dragging it moves the TCP target by the same motion.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable, Collection, Coroutine, Sequence
from typing import Any

import numpy as np
import viser

from pvp.errors import ArrayError, ConfigError
from pvp.sim.visual import MjModel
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
HANDLE_OFFSET = np.array([0.0, 0.0, 0.22])
"""Where the handle sits relative to the TCP (world frame, m): above the hand and its plate."""
LOOK_AT = (0.5, 0.0, 0.25)
# Each eye sits well above the handle (35 degrees for oblique, over 20 for front and side): the
# rotation rings, drawn in the hand's horizontal plane, seen edge-on would lie over the arrows'
# shafts, and a grab meant to move the hand would turn it.
VIEWS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "oblique": ((1.25, -1.05, 1.75), LOOK_AT),
    "front": ((1.7, 0.0, 1.3), LOOK_AT),
    "side": ((0.5, -1.6, 1.3), LOOK_AT),
    "top": ((0.45, -0.05, 1.9), (0.5, 0.0, 0.0)),
}
"""The camera choices of the View buttons: (position, look-at) in the world frame."""
STATUS_ORDER = 1_000_000.0
"""viser's order of the status line: after every button, each browser's own ones included."""


WATCHING_NOTICE_SECONDS = 4.0
"""How long the "Watching" notice stays up; a watcher's drag within that shows no second one."""


def gripper_label(closed: bool) -> str:
    """Label of the gripper toggle button for a gripper state: what a click does."""
    return "Open gripper" if closed else "Close gripper"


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
        model: MjModel,
        plates: Sequence[str],
        slots: Sequence[str],
        *,
        tcp_position: Sequence[float] = (0.4, 0.0, 0.4),
        tcp_wxyz: Sequence[float] = (0.0, 1.0, 0.0, 0.0),
        groups: Collection[int] = DEFAULT_GROUPS,
        handle_scale: float = 0.3,
        camera_position: Sequence[float] = VIEWS["oblique"][0],
    ) -> None:
        """Build the scene mirror and the GUI.

        Args:
            server: The viser server (see :func:`server_on_loopback`).
            model: The compiled MuJoCo model to mirror.
            plates: Plate names offered in the plate dropdown; at least one.
            slots: Slot names offered in the slot dropdown; at least one.
            tcp_position: Initial TCP position (m), world frame; the handle floats above it.
            tcp_wxyz: Initial handle orientation (w, x, y, z). Default: gripper pointing down.
            groups: Geom groups the mirror draws.
            handle_scale: Size of the gizmo in metres (0.3: about 150 px across at the
                default camera).
            camera_position: Where a newly connected browser's camera starts (world frame);
                it looks at the initial handle position.

        Raises:
            ConfigError: If ``plates`` or ``slots`` is empty.
        """
        if not plates:
            raise ConfigError("TeachView needs at least one plate name; got an empty list")
        if not slots:
            raise ConfigError("TeachView needs at least one slot name; got an empty list")
        self._choices = (tuple(plates), tuple(slots))
        self._build(server, model, tcp_position, tcp_wxyz, groups, handle_scale, camera_position)

    def _build(
        self,
        server: viser.ViserServer,
        model: MjModel,
        tcp_position: Sequence[float],
        tcp_wxyz: Sequence[float],
        groups: Collection[int],
        handle_scale: float,
        camera_position: Sequence[float],
    ) -> None:
        """The mirror, the handle, who steers, the controls, the status and the wrist image."""
        self._server = server
        self.commands: queue.Queue[TeachCommand] = queue.Queue()
        self._lock = threading.Lock()
        self._gripper_closed = False
        self._controller: int | None = None  # the client id of the browser that steers
        self._clients: dict[int, tuple[viser.GuiMarkdownHandle, viser.GuiButtonHandle]] = {}
        self._ever_connected = False
        self._told_watching: dict[int, float] = {}  # client id -> when its notice went up
        self._tcp = (np.asarray(tcp_position, dtype=float), np.asarray(tcp_wxyz, dtype=float))

        self.mirror = SceneMirror(server, model, root="/scene", groups=groups)
        self._handle_scale = handle_scale
        self._marker_shown = False
        self._add_handle()
        server.scene.set_up_direction("+z")  # MuJoCo's world is z-up
        server.initial_camera.position = np.asarray(camera_position, dtype=float)
        server.initial_camera.look_at = np.asarray(tcp_position, dtype=float)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)

        gui = server.gui
        self._add_controls(gui)
        # Buttons, not a dropdown: a dropdown sends nothing when its current choice is picked
        # again, so the view an orbit left could not be had back.
        self.view_buttons = gui.add_button_group("View", tuple(VIEWS))
        self.view_buttons.on_click(self._on_view)
        # The status grows and shrinks with its message, and each browser's role line and Take
        # control button come and go: below every button, so that none moves under the pointer.
        self._status = gui.add_markdown("**Status:** ready", order=STATUS_ORDER)
        self._wrist = gui.add_image(
            np.zeros(WRIST_SHAPE, dtype=np.uint8), label="Wrist camera", order=STATUS_ORDER + 1
        )

    def _add_controls(self, gui: viser.GuiApi) -> None:
        """The banner, the teaching buttons and the reset's dropdowns, at the panel's top."""
        plates, slots = self._choices
        self._recording = gui.add_markdown(_recording_text(False, 0))
        self.buttons: dict[str, viser.GuiButtonHandle] = {
            "record": gui.add_button("Record", color="red"),
            "stop_save": gui.add_button("Stop and save", color="green"),
            "discard": gui.add_button("Discard"),
            "gripper": gui.add_button(gripper_label(False)),
        }
        self.plate_dropdown = gui.add_dropdown("Plate", plates, initial_value=plates[0])
        self.slot_dropdown = gui.add_dropdown("Slot", slots, initial_value=slots[0])
        self.buttons["reset"] = gui.add_button("Reset scene")
        # async callbacks run on viser's event loop in arrival order; plain `def` callbacks run
        # in a thread pool and could enqueue two quick clicks out of order.
        self.buttons["record"].on_click(self._make_simple(RecordCmd()))
        self.buttons["stop_save"].on_click(self._make_simple(StopSaveCmd()))
        self.buttons["discard"].on_click(self._make_simple(DiscardCmd()))
        self.buttons["gripper"].on_click(self._on_gripper)
        self.buttons["reset"].on_click(self._on_reset)

    def _add_handle(self) -> None:
        """Put a new handle (and its recording marker) at the TCP, replacing the old one.

        A page keeps drawing a handle where it was dragged when the server's move back arrives
        mid-drag, and viser sends no pose equal to the one it last sent; a new node is drawn
        where the server puts it on every page.
        """
        with self._lock:
            tcp, wxyz = self._tcp
            shown = self._marker_shown
        self.handle = self._server.scene.add_transform_controls(
            "/teach/tcp",
            scale=self._handle_scale,
            line_width=4.0,
            disable_sliders=True,
            depth_test=False,
            position=tcp + HANDLE_OFFSET,
            wxyz=wxyz,
        )
        # Red, around the handle, while a demo records: seen wherever the eye is.
        self._recording_marker = self._server.scene.add_icosphere(
            "/teach/tcp/recording",
            radius=0.06,
            color=(230, 30, 30),
            opacity=0.45,
            material="toon3",
            visible=shown,
        )
        self.handle.on_update(self._on_handle)

    # ---- callbacks (viser event loop): build a command, enqueue it, nothing else ----

    def _make_simple(
        self, command: TeachCommand
    ) -> Callable[[viser.GuiEvent], Coroutine[Any, Any, None]]:
        async def callback(event: viser.GuiEvent) -> None:
            if self._steers(event):
                self.commands.put_nowait(command)

        return callback

    async def _on_gripper(self, event: viser.GuiEvent) -> None:
        if not self._steers(event):
            return
        with self._lock:
            self._gripper_closed = not self._gripper_closed
            closed = self._gripper_closed
        self.buttons["gripper"].label = gripper_label(closed)
        self.commands.put_nowait(GripperCmd(closed=closed))

    async def _on_reset(self, event: viser.GuiEvent) -> None:
        if not self._steers(event):
            return
        plate = str(self.plate_dropdown.value)
        slot = str(self.slot_dropdown.value)
        self.commands.put_nowait(ResetCmd(plate=plate, slot=slot))

    async def _on_handle(self, event: viser.TransformControlsEvent) -> None:
        if not self._steers(event):
            self._show_tcp()  # undo a watcher's drag
            return
        tcp = np.asarray(event.target.position, dtype=float) - HANDLE_OFFSET
        wxyz = np.asarray(event.target.wxyz, dtype=float)
        with self._lock:
            self._tcp = (tcp, wxyz)
        self.commands.put_nowait(
            HandleCmd(position=tuple(float(v) for v in tcp), wxyz=tuple(float(v) for v in wxyz))
        )

    async def _on_view(self, event: viser.GuiEvent) -> None:
        if event.client is None:
            return
        position, look_at = VIEWS[str(event.target.value)]
        with event.client.atomic():
            event.client.camera.position = np.asarray(position, dtype=float)
            event.client.camera.look_at = np.asarray(look_at, dtype=float)

    # ---- who steers ----

    @property
    def controller(self) -> int | None:
        """The client id of the browser that steers (None before any connects)."""
        with self._lock:
            return self._controller

    @property
    def unattended(self) -> bool:
        """Whether every browser has gone since one connected: nobody steers or watches."""
        with self._lock:
            return self._ever_connected and not self._clients

    def _steers(self, event: viser.GuiEvent | viser.TransformControlsEvent) -> bool:
        """Whether an event comes from the steering browser; tells a watcher why not."""
        if event.client_id is None:  # sent by the server itself
            return True
        with self._lock:
            if self._controller is None:
                self._controller = event.client_id
            steers = event.client_id == self._controller
            # One drag sends an event per pointer move: one notice per drag, not a stack.
            now = time.monotonic()
            tell = not steers and now - self._told_watching.get(event.client_id, -np.inf) > (
                WATCHING_NOTICE_SECONDS
            )
            if tell:
                self._told_watching[event.client_id] = now
        if tell and event.client is not None:
            event.client.add_notification(
                "Watching",
                "Another browser steers the arm; press Take control first.",
                auto_close_seconds=WATCHING_NOTICE_SECONDS,
            )
        self._show_roles()
        return steers

    def _on_connect(self, client: viser.ClientHandle) -> None:
        role = client.gui.add_markdown("")
        take = client.gui.add_button("Take control")
        take.on_click(lambda _event, cid=client.client_id: self._take_control(cid))
        with self._lock:
            self._clients[client.client_id] = (role, take)
            self._ever_connected = True
            if self._controller is None:
                self._controller = client.client_id
        self._show_roles()

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._clients.pop(client.client_id, None)
            if self._controller == client.client_id:
                self._controller = min(self._clients, default=None)
        self._show_roles()

    def _take_control(self, client_id: int) -> None:
        with self._lock:
            self._controller = client_id
        # That page may still draw the handle where a drag it made while watching left it: its
        # first drag would then send that pose. A new handle at the hand ends that.
        self._add_handle()
        self._show_roles()

    def _show_roles(self) -> None:
        with self._lock:
            clients, controller = dict(self._clients), self._controller
        for cid, (role, take) in clients.items():
            steers = cid == controller
            role.content = (
                "**Control:** you steer the arm"
                if steers
                else "**Control:** watching; another browser steers the arm"
            )
            take.visible = not steers

    def _show_tcp(self) -> None:
        with self._lock:
            tcp, wxyz = self._tcp
        with self._server.atomic():
            self.handle.position = tcp + HANDLE_OFFSET
            self.handle.wxyz = wxyz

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
            position: (3,) the TCP's position, metres, world frame (the handle floats
                :data:`HANDLE_OFFSET` above it).
            wxyz: (4,) unit quaternion.
        """
        with self._lock:
            self._tcp = (np.asarray(position, dtype=float), np.asarray(wxyz, dtype=float))
        self._show_tcp()

    def set_recording(self, recording: bool, steps: int) -> None:
        """Show whether a demo records: a banner at the top of the panel, a red ball on the
        handle.

        Args:
            recording: True while recording.
            steps: Steps recorded so far.
        """
        self._recording.content = _recording_text(recording, steps)
        with self._lock:
            self._marker_shown = bool(recording)
        self._recording_marker.visible = bool(recording)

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


def _recording_text(recording: bool, steps: int) -> str:
    # Two short lines in either state, so the buttons below never move when it changes.
    if recording:
        return f"## 🔴 Recording\n{steps} steps; Stop and save once placed."
    return "## Not recording\nPress Record to start a demo."
