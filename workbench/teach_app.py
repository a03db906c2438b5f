"""The interactive teaching app: the simulation thread behind the browser's teach view.

One thread owns the ``MjData``. It steps physics in real time, drains the view's command
queue (callbacks only enqueue), applies the commands to a :class:`teleop.TeachingSession`,
mirrors body poses to the browser at :attr:`TeachApp.mirror_hz` and pushes the wrist image
and status line. Saved demos are written one durable episode at a time, so closing the browser
(or killing the process) mid-recording loses only the demo in progress.

Stop and save judges where the demo ended with the shared placement test
(the world's :meth:`~pvp.world.World.resting`) and records it as the episode's ``placed`` and
``placed_in`` attributes. An unplaced demo is not written at once: the status line says why it
is not placed, and a second Stop and save keeps it (``placed=False``); Discard drops it.
A demo whose write fails (a full disk) is kept in memory: Stop and save tries again. Only
Discard drops a demo: Record and Reset scene refuse, saying why, while one records or waits.
While every browser has gone the simulation holds, so a recording counts no steps until a page
opens again.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import numpy as np

from pvp.collection.bundle import SimBundle
from pvp.collection.config import CollectionConfig
from pvp.collection.start import PickUp, pick_up
from pvp.dataset import DatasetMeta, DatasetWriter
from pvp.errors import PvpError
from pvp.outcomes import FailureMode
from pvp.placement import PlacementResult
from pvp.se3 import matrix_to_quat, pose_from_pos_quat
from pvp.seeding import SeedTree, TeachingStreams
from pvp.sim.scene import Scene
from pvp.sim.world import SimWorld
from pvp.words import counted
from teleop.session import Recording, TeachingSession
from teleop.start import stand_in_slot
from workbench.commands import (
    DiscardCmd,
    GripperCmd,
    HandleCmd,
    RecordCmd,
    ResetCmd,
    StopSaveCmd,
    TeachCommand,
    drain,
)
from workbench.teach_view import TeachView

log = logging.getLogger(__name__)

PICK_UP_TRIES = 3  # pick-ups a reset makes before it asks the user to reset again


class TeachApp:
    """Runs the simulation for a :class:`TeachView` and saves demos to a dataset file.

    Args:
        scene: The dish-rack scene (built on any thread; rendering happens on :meth:`run`'s).
        view: The browser view (its dropdowns list the scene's plates and slots).
        out: Dataset file; created on the first save (appended to when ``resume``).
        meta: Dataset settings (source ``kinesthetic``, teacher ``human``).
        resume: Append to an existing file.
        streams: Where the resets' pick-ups draw from: the run's teaching streams
            (:meth:`pvp.seeding.SeedTree.teaching`); seed 0's for a new file when None.
    """

    mirror_hz = 25.0
    wrist_hz = 5.0
    step_chunk = 0.01  # sim seconds per physics batch between command checks
    max_lag = 0.1  # s: a shorter lag behind wall time is made up, a longer one (a stall) dropped

    def __init__(
        self,
        scene: Scene,
        view: TeachView,
        out: Path,
        meta: DatasetMeta,
        resume: bool = False,
        streams: TeachingStreams | None = None,
    ) -> None:
        self.scene = scene
        self.view = view
        self.out = Path(out)
        self.meta = meta
        self.resume = resume
        self.streams = streams if streams is not None else SeedTree(0).teaching()
        self.bundle: SimBundle | None = None  # made on the simulation thread (EGL)
        self.session: TeachingSession | None = None
        self.start: PickUp | None = None
        self.writer: DatasetWriter | None = None
        self.saved = 0
        self.unconfirmed: Recording | None = None  # an unplaced demo awaiting a second save
        # the unconfirmed demo's judgement
        self._unplaced = PlacementResult(False, None, "not judged", FailureMode.MISPLACED)
        self.unsaved: tuple[Recording, PlacementResult] | None = None  # its write failed
        self.message = ""
        self.sim_seconds = 0.0  # since the last reset
        self.wall_seconds = 0.0  # since the last reset, less the stalls dropped
        self.ready = threading.Event()
        self.error: BaseException | None = None

    # ----- commands ------------------------------------------------------------------------------
    def _reset(self, plate: str, slot: str) -> None:
        session = self.session
        assert session is not None
        session.discard()
        self.unconfirmed = self.unsaved = None
        session.release_arm()
        bundle = self.bundle
        assert bundle is not None
        self.start = None
        try:
            self._hand_over(bundle, plate, slot)
        except PvpError as exc:
            self.message = f"reset: {exc}"
        session.sync_to_arm()
        tcp = self.scene.tcp_pose()
        self.view.set_handle_pose(tcp[:3, 3], matrix_to_quat(tcp[:3, :3]))
        self.view.set_gripper_closed(session.gripper_closed)

    def _hand_over(self, bundle: SimBundle, plate: str, slot: str) -> None:
        """Stand ``plate`` in ``slot`` and pick it up, afresh after a miss (a pick-up misses
        now and then, as PvP's own do), at most ``PICK_UP_TRIES`` times."""
        for _ in range(PICK_UP_TRIES):
            bundle.reset_scene()
            stand_in_slot(self.world, plate, slot)
            picked = pick_up(bundle, plate, bundle.rng)
            if isinstance(picked, PickUp):
                self.start = picked
                self.message = f"holding {plate} from {slot}; place it in a slot"
                return
        self.message = (
            f"reset: {picked.reason} ({PICK_UP_TRIES} tries); press Reset scene to try again"
        )

    def _judge(self) -> PlacementResult:
        """Whether the held plate is placed where the demo ended (moves nothing)."""
        if self.start is None:
            return PlacementResult(
                False, None, "no plate was handed to the arm at the reset", FailureMode.MISPLACED
            )
        return self.world.resting(self.start.object_name)

    def _save(self) -> None:
        session = self.session
        assert session is not None
        if self.unsaved is not None:  # its write failed: try again
            self._write(*self.unsaved)
            return
        if self.unconfirmed is not None:  # the second press: keep it as an unplaced demo
            rec, self.unconfirmed = self.unconfirmed, None
            self._write(rec, self._unplaced)
            return
        rec = session.stop_recording()
        if rec.num_steps < 1:
            self.message = "too short to save (under 0.2 s); discarded"
            return
        placed = self._judge()
        if placed.success:
            self._write(rec, placed)
            return
        self.unconfirmed, self._unplaced = rec, placed
        plate = self.start.object_name if self.start is not None else "the plate"
        self.message = (
            f"{plate} is not placed ({placed.reason}): press Stop and save again to keep it "
            "as an unplaced demo, or Discard"
        )

    def _write(self, rec: Recording, placed: PlacementResult) -> None:
        """Save a demo; if that fails, keep it in memory for the following save and say why."""
        session = self.session
        assert session is not None
        attrs: dict[str, str | int | float | bool] = {
            "placed": placed.success,
            "placed_in": placed.target or "",
        }
        if self.start is not None:
            attrs.update(plate=self.start.object_name, slot=self.start.home)
        try:
            if self.writer is None:
                self.writer = DatasetWriter(self.out, self.meta, resume=self.resume)
                self.resume = True
            index = session.save(self.writer, rec, attrs)
        except PvpError as exc:
            self.unsaved = (rec, placed)
            self.message = f"not saved: {exc}; press Stop and save to try again, or Discard"
            return
        self.unsaved = None
        self.saved += 1
        where = f"placed in {placed.target}" if placed.success else "unplaced"
        self.message = f"saved demo_{index} ({rec.num_steps} steps), {where}"

    def apply(self, cmd: TeachCommand) -> None:
        """Apply one command from the view (on the simulation thread)."""
        session = self.session
        assert session is not None
        try:
            if isinstance(cmd, HandleCmd):
                session.set_target(pose_from_pos_quat(np.array(cmd.position), np.array(cmd.wxyz)))
            elif isinstance(cmd, GripperCmd):
                session.set_gripper(cmd.closed)
            elif isinstance(cmd, RecordCmd | ResetCmd) and self._demo_in_hand():
                name = "Record" if isinstance(cmd, RecordCmd) else "Reset scene"
                self.message = f"{name} does nothing while {self._demo_in_hand()}"
            elif isinstance(cmd, RecordCmd):
                session.start_recording()
                self.message = ""
            elif isinstance(cmd, StopSaveCmd):
                self._save()
            elif isinstance(cmd, DiscardCmd):
                session.discard()
                self.unconfirmed = self.unsaved = None
                self.message = "discarded"
            elif isinstance(cmd, ResetCmd):
                self._reset(cmd.plate, cmd.slot)
        except PvpError as exc:  # a click that does not fit the state: say so, keep running
            self.message = str(exc)

    def _demo_in_hand(self) -> str:
        """The demo Record or Reset scene would drop now and how to keep it ("" if none)."""
        session = self.session
        if self.unsaved is not None:
            return "a demo whose write failed waits: press Stop and save to try again, or Discard"
        if self.unconfirmed is not None:
            return "an unplaced demo waits: press Stop and save to keep it, or Discard"
        if session is not None and session.recording:
            return "a demo is recording: press Stop and save or Discard"
        return ""

    def status_line(self) -> str:
        """Recording or not, steps so far, demos saved, reachability, last message."""
        session = self.session
        parts = [session.status if session is not None else "starting"]
        parts.append(f"{counted(self.saved, 'demo')} saved")
        if self.message:
            parts.append(self.message)
        return "; ".join(parts)

    # ----- the loop ------------------------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        """The simulation thread's body: returns when ``stop`` is set."""
        try:
            self._run(stop)
        except BaseException as exc:  # surfaced by the caller; the thread must not die silently
            self.error = exc
            self.ready.set()
            raise

    @property
    def world(self) -> SimWorld:
        """The simulated world the session steers (there once :meth:`run` has started)."""
        if self.bundle is None:
            raise RuntimeError("the simulation thread has not started")
        return self.bundle.world

    def _pause_while_unattended(self, stop: threading.Event) -> float:
        """Hold the simulation, and so a recording, while no browser is connected.

        Returns:
            The wall seconds it held (0.0 when a browser is connected).
        """
        if not self.view.unattended:
            return 0.0
        session = self.session
        recording = session is not None and session.recording
        log.info(
            "no browser connected: paused%s until a page opens",
            " (the demo recording keeps its steps)" if recording else "",
        )
        start = time.perf_counter()
        while self.view.unattended and not stop.wait(0.05):
            pass
        return time.perf_counter() - start

    def _run(self, stop: threading.Event) -> None:
        # The bundle's cameras hold EGL contexts: made and used on this thread only.
        cfg = CollectionConfig(task=self.scene.config.task, scene=self.scene.config)
        self.bundle = SimBundle(cfg, self.streams.pick_up, self.scene)
        self.session = TeachingSession(self.world)
        try:
            self._reset(str(self.view.plate_dropdown.value), str(self.view.slot_dropdown.value))
            self.ready.set()
            d = self.scene.data
            wall0, sim0 = time.perf_counter(), self.world.time
            next_mirror = next_wrist = 0.0
            while not stop.is_set():
                wall0 += self._pause_while_unattended(stop)
                for cmd in drain(self.view.commands):
                    self.apply(cmd)
                    if isinstance(cmd, ResetCmd):  # the reset's grasp ran in sim time
                        wall0, sim0 = time.perf_counter(), self.world.time
                wall = time.perf_counter() - wall0
                behind = wall - (self.world.time - sim0)
                if behind > self.max_lag:  # a stall: drop the lost time rather than race it
                    log.debug("%.2f s behind wall time; dropped", behind)
                    wall0 += behind
                    wall -= behind
                if self.world.time - sim0 < wall:
                    self.world.wait(self.step_chunk)
                else:
                    time.sleep(0.002)
                now = time.perf_counter()
                if now >= next_mirror:
                    self.view.update_scene(d.xpos.copy(), d.xquat.copy())
                    next_mirror = now + 1.0 / self.mirror_hz
                if now >= next_wrist:
                    self.view.set_wrist_image(self.session.wrist_image())
                    self.view.set_status(self.status_line())
                    self.view.set_recording(self.session.recording, self.session.steps_recorded)
                    next_wrist = now + 1.0 / self.wrist_hz
                self.sim_seconds = self.world.time - sim0
                self.wall_seconds = time.perf_counter() - wall0
        finally:
            if self.session.recording:
                log.warning("stopped mid-recording: the demo in progress is not saved")
            if self.unconfirmed is not None:
                log.warning("stopped before a second Stop and save: the unplaced demo is not saved")
            if self.unsaved is not None:
                log.warning("stopped with a demo whose write failed: it is not saved")
            self.session.close()
            self.bundle.close()
            if self.writer is not None:  # lets go of the file's lock: the process may live on
                self.writer.close()
