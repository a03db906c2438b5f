"""The teach app's Stop and save, driven by queued commands: each demo records whether it placed,
and an unplaced one is saved only when asked again."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

import pvp.dataset
import pvp.dataset.disk
import workbench.teach_app
from pvp.collection.start import Unretrieved
from pvp.dataset import DatasetMeta, open_dataset, summarize
from pvp.placement import PlacementResult
from pvp.sim.scene import build_scene
from pvp.sim.world import SimWorld
from workbench.commands import DiscardCmd, RecordCmd, ResetCmd, StopSaveCmd
from workbench.teach_app import TeachApp
from workbench.teach_view import TeachView


def _wait(predicate, what: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


@contextlib.contextmanager
def _running_app(server, tmp_path: Path, ready_s: float) -> Iterator[TeachApp]:
    """A teach app on its simulation thread, once its first reset is done."""
    scene = build_scene()
    plates = [n for n, o in scene.objects.items() if o.category == "plate"]
    view = TeachView(server, scene.model, plates, [s.name for s in scene.slots])
    meta = DatasetMeta("kinesthetic", "human", "dishrack", False, 0, {})
    teach = TeachApp(scene, view, tmp_path / "human.hdf5", meta)
    stop = threading.Event()
    thread = threading.Thread(target=teach.run, args=(stop,), daemon=True)
    thread.start()
    try:
        assert teach.ready.wait(ready_s) and teach.error is None
        yield teach
    finally:
        stop.set()
        thread.join(timeout=10)


@pytest.fixture()
def app(server, tmp_path) -> Iterator[TeachApp]:
    """A running teach app holding a plate at the clearance pose (in the air)."""
    with _running_app(server, tmp_path, ready_s=60) as teach:
        assert teach.start is not None, teach.message
        yield teach
    assert teach.error is None


def _record(app: TeachApp) -> None:
    app.view.commands.put(RecordCmd())
    _wait(lambda: app.session.steps_recorded >= 2, "two recorded steps")


def _press(app: TeachApp, cmd, until, what: str) -> None:
    app.view.commands.put(cmd)
    _wait(until, what)


def test_an_unplaced_demo_is_kept_only_on_a_second_stop_and_save(app: TeachApp) -> None:
    out: Path = app.out
    _record(app)
    _press(app, StopSaveCmd(), lambda: "not placed" in app.message, "the unplaced warning")
    assert app.start.object_name in app.message and "Stop and save again" in app.message
    assert "not placed" in app.status_line()
    assert app.saved == 0 and not out.exists()  # asked, nothing written yet
    _press(app, StopSaveCmd(), lambda: app.saved == 1, "the second press to save it")
    assert "unplaced" in app.message
    reader = open_dataset(out)
    assert reader.placed == (False,) and reader.placed_indices() == ()
    attrs = reader.episode(0).attrs
    assert attrs["placed"] is False and attrs["placed_in"] == ""
    assert attrs["plate"] == app.start.object_name and attrs["slot"] == app.start.home
    assert summarize(out).unplaced == 1


def test_discard_drops_an_unplaced_demo_waiting_to_be_confirmed(app: TeachApp) -> None:
    _record(app)
    _press(app, StopSaveCmd(), lambda: "not placed" in app.message, "the unplaced warning")
    _press(app, DiscardCmd(), lambda: app.message == "discarded", "the discard")
    _press(app, StopSaveCmd(), lambda: "not recording" in app.message, "nothing left to save")
    assert app.saved == 0 and not app.out.exists()


def test_a_placed_demo_is_saved_at_once_with_its_target(app: TeachApp, monkeypatch) -> None:
    # The judgement is the world's (tests/test_placement.py); here it says "placed".
    judged = []

    def placed_in_slot_5(_world, name: str) -> PlacementResult:
        judged.append(name)
        return PlacementResult(True, "slot_5")

    monkeypatch.setattr(SimWorld, "resting", placed_in_slot_5)
    _record(app)
    _press(app, StopSaveCmd(), lambda: app.saved == 1, "the save")
    assert judged == [app.start.object_name]
    assert "placed in slot_5" in app.message
    reader = open_dataset(app.out)
    assert reader.placed == (True,) and reader.placed_indices() == (0,)
    attrs = reader.episode(0).attrs
    assert attrs["placed"] is True and attrs["placed_in"] == "slot_5"


def test_a_demo_whose_write_fails_is_kept_for_another_try(app: TeachApp, monkeypatch) -> None:
    monkeypatch.setattr(SimWorld, "resting", lambda _w, _n: PlacementResult(True, "slot_2"))
    monkeypatch.setattr(pvp.dataset.disk, "free_bytes", lambda _path: 10_000)  # a full disk
    _record(app)
    _press(app, StopSaveCmd(), lambda: "not saved" in app.message, "the failed save")
    assert "no space" in app.message and "Stop and save to try again" in app.message
    assert app.saved == 0 and app.unsaved is not None
    monkeypatch.setattr(pvp.dataset.disk, "free_bytes", lambda _path: 10**12)  # room made
    _press(app, StopSaveCmd(), lambda: app.saved == 1, "the second try")
    assert open_dataset(app.out).placed == (True,)


def test_a_reset_picks_the_plate_up_afresh_after_a_miss(server, tmp_path, monkeypatch) -> None:
    # A stand-in miss first, then the real pick-ups: the reset ends holding the plate.
    real, calls = workbench.teach_app.pick_up, []

    def pick_up(bundle, plate, rng):
        calls.append(plate)
        if len(calls) == 1:
            bundle.robot.wait(0.1)  # a miss leaves the plate where the cycle left it
            return Unretrieved(plate, "TR gave up after 3 regrasps (stand-in)")
        return real(bundle, plate, rng)

    monkeypatch.setattr(workbench.teach_app, "pick_up", pick_up)
    with _running_app(server, tmp_path, ready_s=120) as teach:
        assert len(calls) >= 2
        assert teach.start is not None, teach.message
        assert teach.message.startswith("holding ")


class _Session:
    """The parts of a teaching session that Record, Reset scene and Discard touch."""

    def __init__(self, recording: bool) -> None:
        self.recording = recording
        self.calls: list[str] = []

    def start_recording(self) -> None:
        self.calls.append("start_recording")
        self.recording = True

    def discard(self) -> None:
        self.calls.append("discard")
        self.recording = False

    def release_arm(self) -> None:
        self.calls.append("release_arm")


def _app_holding(tmp_path: Path, held: str) -> TeachApp:
    meta = DatasetMeta("kinesthetic", "human", "dishrack", False, 0, {})
    app = TeachApp(None, None, tmp_path / "human.hdf5", meta)  # type: ignore[arg-type]
    app.session = _Session(recording=held == "recording")  # type: ignore[assignment]
    if held == "unplaced":
        app.unconfirmed = object()  # type: ignore[assignment]
    elif held == "unwritten":
        app.unsaved = (object(), PlacementResult(True, "slot_1"))  # type: ignore[assignment]
    return app


@pytest.mark.parametrize("held", ["recording", "unplaced", "unwritten"])
@pytest.mark.parametrize("cmd", [RecordCmd(), ResetCmd(plate="blue_plate", slot="slot_1")])
def test_record_and_reset_never_drop_a_demo_in_hand(tmp_path: Path, held: str, cmd) -> None:
    app = _app_holding(tmp_path, held)
    pending = (app.unconfirmed, app.unsaved)
    app.apply(cmd)
    assert app.session.calls == [] and app.session.recording == (held == "recording")
    assert (app.unconfirmed, app.unsaved) == pending  # the demo still waits
    assert "does nothing while" in app.message and "Discard" in app.message
    app.apply(DiscardCmd())  # only Discard drops it
    assert app.unconfirmed is None and app.unsaved is None and not app.session.recording


def test_the_app_lets_go_of_its_file_when_it_stops(server, tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(SimWorld, "resting", lambda _w, _n: PlacementResult(True, "slot_2"))
    with _running_app(server, tmp_path, ready_s=120) as teach:
        _record(teach)
        _press(teach, StopSaveCmd(), lambda: teach.saved == 1, "the save")
    # The app object outlives its run (the terminal app keeps it): the file must be free.
    with pvp.dataset.DatasetWriter(teach.out, teach.meta, resume=True) as writer:
        assert writer.episodes == 1
