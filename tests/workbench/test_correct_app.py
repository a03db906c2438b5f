"""The correction app driven by queued commands: a takeover between policy steps, the arm
following the handle from where the hand is, Stop and save, Discard, the next rollout, a
rollout the policy ends alone, and the pace of wall time."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import pvp.dataset
import pvp.dataset.disk
from pvp.dataset import DatasetWriter, open_dataset
from pvp.evaluation.rollout import RolloutConfig
from pvp.placement import PlacementResult
from pvp.se3 import matrix_to_quat
from pvp.sim.config import SceneConfig
from pvp.sim.scene import build_scene
from pvp.sim.world import SimWorld
from teleop.correct_run import CorrectionSettings
from tests.teleop.test_correction import HOVER, ConstantPolicy
from workbench.commands import DiscardCmd, GripperCmd, HandleCmd, StopSaveCmd, TakeOverCmd
from workbench.correct_app import CorrectApp
from workbench.correct_view import CorrectView
from workbench.teach_view import HANDLE_OFFSET

HORIZON = 12  # policy steps before a rollout the policy never ends times out (2.4 s)


def _wait(predicate, what: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


@pytest.fixture()
def app(server, tmp_path: Path) -> Iterator[CorrectApp]:
    """Two rollouts of a policy that holds the plate where it is, on the app's thread."""
    settings = CorrectionSettings(
        rollouts=2, seed=3, rollout=RolloutConfig(horizon=HORIZON), corrector="human"
    )
    scene = build_scene(SceneConfig(task="dishrack"))
    view = CorrectView(server, scene.model)
    stop = threading.Event()
    with DatasetWriter(tmp_path / "fixes.hdf5", settings.meta()) as writer:
        correct = CorrectApp(scene, view, ConstantPolicy(HOVER), writer, settings)
        thread = threading.Thread(target=correct.run, args=(stop,), daemon=True)
        thread.start()
        try:
            assert correct.ready.wait(60) and correct.error is None
            yield correct
        finally:
            stop.set()
            thread.join(timeout=20)
    assert correct.error is None


def _drag(app: CorrectApp, offset: np.ndarray, moves: int = 10) -> None:
    """What a drag of the handle enqueues: poses from the hand to ``offset`` from it."""
    tcp = app.scene.tcp_pose()
    wxyz = tuple(matrix_to_quat(tcp[:3, :3]).tolist())
    for k in range(1, moves + 1):
        position = tcp[:3, 3] + offset * k / moves
        app.view.commands.put(HandleCmd(tuple(position.tolist()), wxyz))
        time.sleep(0.05)


def test_a_takeover_a_save_then_a_rollout_the_policy_ends_alone(app: CorrectApp) -> None:
    _wait(lambda: app.phase == "watching" and app.step >= 3, "three policy steps")
    app.view.commands.put(StopSaveCmd())  # nothing to save while the policy acts
    _wait(lambda: "press Take over" in app.message, "the refusal")
    assert app.session is None and app.view.buttons["stop_save"].disabled
    app.view.commands.put(TakeOverCmd())
    _wait(lambda: app.session is not None, "the takeover")
    at = app.step
    session = app.session
    # The session targets the hand as it was, and the handle sits on it: no jump.
    hand = app.scene.tcp_pose()
    assert np.linalg.norm(session.target[:3, 3] - hand[:3, 3]) < 0.005
    handle = np.subtract(app.view.handle.position, HANDLE_OFFSET)
    assert np.linalg.norm(handle - hand[:3, 3]) < 0.005
    assert not app.view.buttons["stop_save"].disabled and app.view.buttons["take_over"].disabled
    _drag(app, np.array([0.0, 0.04, 0.02]))
    _wait(lambda: session.steps_recorded >= 4, "four recorded steps")
    moved = app.scene.tcp_pose()[:3, 3] - hand[:3, 3]
    assert moved[1] > 0.02, moved  # the arm followed the handle
    app.view.commands.put(StopSaveCmd())  # held in the air: not placed, asked again
    _wait(lambda: app.confirming, "the unplaced warning")
    assert "not placed" in app.message and "press it again" in app.message
    assert app.writer.episodes == 0
    app.view.commands.put(GripperCmd(closed=True))  # still correcting: commands go on
    app.view.commands.put(StopSaveCmd())
    _wait(lambda: len(app.outcomes) == 1, "the save")
    assert "taken over at step" in app.message
    # The page shows the saved line on while the next rollout plays, not for the draw alone.
    _wait(lambda: app.index == 1 and app.phase == "watching" and app.step >= 2, "rollout 2")
    assert "saved demo_0: taken over at step" in app.status_line()
    _wait(lambda: app.phase == "done", "the second rollout, to its horizon", timeout_s=120)
    first, second = app.outcomes
    assert first.takeover_step == at > 0 and first.trigger == "person" and not first.placed
    assert second.takeover_step == -1 and second.steps == HORIZON
    data = open_dataset(app.writer.path)
    assert data.meta.source == "correction" and data.meta.teacher == "human"
    assert data.num_episodes == 2 and data.placed == (False, False)
    corrected = data.episode(0)
    expert = corrected.obs["expert"][:, 0]
    assert not expert[:at].any() and expert[at:].all() and len(expert) > at + 3
    np.testing.assert_array_equal(corrected.actions[:at], np.tile(HOVER, (at, 1)))
    assert corrected.attrs["takeover_step"] == at and corrected.attrs["trigger"] == "person"
    ee = corrected.obs["ee_pose"]
    assert ee[-1, 1] - ee[at, 1] > 0.02  # the person's part holds the drag (world +y)
    alone = data.episode(1)
    assert alone.attrs["takeover_step"] == -1 and not alone.obs["expert"].any()
    assert alone.num_samples == HORIZON


def test_the_rollouts_keep_to_wall_time(app: CorrectApp) -> None:
    _wait(lambda: app.phase == "watching" and app.step >= 1, "the first policy step")
    wall0, sim0, step0 = time.perf_counter(), app.scene.data.time, app.step
    time.sleep(1.2)
    wall1, sim1, step1 = time.perf_counter(), app.scene.data.time, app.step
    assert app.index == 0 and app.phase == "watching"  # one rollout, its clock unbroken
    ratio = (sim1 - sim0) / (wall1 - wall0)
    assert 0.9 <= ratio <= 1.1, f"simulated / wall time while watching: {ratio:.2f}"
    assert 4 <= step1 - step0 <= 8  # 5 Hz policy steps


def test_a_placed_correction_is_saved_at_once_with_its_target(app: CorrectApp, monkeypatch):
    # The judgement is the world's (tests/test_placement.py); here it says "placed".
    judged = []

    def placed_in_slot_5(_world, name: str) -> PlacementResult:
        judged.append(name)
        return PlacementResult(True, "slot_5")

    monkeypatch.setattr(SimWorld, "resting", placed_in_slot_5)
    _wait(lambda: app.phase == "watching" and app.step >= 2, "two policy steps")
    app.view.commands.put(TakeOverCmd())
    _wait(lambda: app.session is not None, "the takeover")
    _wait(lambda: app.session is None or app.session.steps_recorded >= 2, "two recorded steps")
    app.view.commands.put(StopSaveCmd())
    _wait(lambda: len(app.outcomes) == 1, "the save")
    assert len(judged) == 1 and not app.confirming  # one press was enough
    assert "placed in slot_5" in app.message
    episode = open_dataset(app.writer.path).episode(0)
    assert episode.attrs["placed"] is True and episode.attrs["placed_in"] == "slot_5"
    assert episode.attrs["object"] == judged[0]


def test_a_rollout_whose_write_fails_waits_for_stop_and_save(app: CorrectApp, monkeypatch):
    monkeypatch.setattr(pvp.dataset.disk, "free_bytes", lambda _path: 10_000)  # a full disk
    _wait(lambda: "not saved" in app.message, "the failed write of the first rollout")
    assert "no space" in app.message and "Stop and save to try again" in app.message
    assert app.writer.episodes == 0 and app.index == 0  # the next rollout waits
    assert not app.view.buttons["stop_save"].disabled
    monkeypatch.setattr(pvp.dataset.disk, "free_bytes", lambda _path: 10**12)  # room made
    app.view.commands.put(StopSaveCmd())
    _wait(lambda: len(app.outcomes) == 1, "the second try")
    assert app.writer.episodes == 1 and app.outcomes[0].takeover_step == -1


def test_a_take_over_pressed_between_rollouts_is_not_applied_to_the_next(app: CorrectApp):
    _wait(lambda: app.phase == "drawing", "the first start being drawn")
    app.view.commands.put(TakeOverCmd())
    _wait(lambda: app.phase == "watching" and app.step >= 3, "three policy steps")
    assert app.session is None and "Take over came between rollouts" in app.message


def test_discard_drops_the_correction_unwritten_and_replays_the_same_start(app: CorrectApp):
    _wait(lambda: app.phase == "watching" and app.step >= 3, "three policy steps")
    assert app.view.buttons["discard"].disabled and app.view.discard_key.disabled
    app.view.commands.put(TakeOverCmd())
    _wait(lambda: app.session is not None, "the takeover")
    assert not app.view.buttons["discard"].disabled and not app.view.discard_key.disabled
    _drag(app, np.array([0.0, 0.04, 0.02]))
    app.view.commands.put(StopSaveCmd())  # held in the air: asked again, not written
    _wait(lambda: app.confirming, "the unplaced warning")
    assert "Discard to drop it" in app.message
    app.view.commands.put(DiscardCmd())  # a second Stop and save would have kept it
    _wait(lambda: app.session is None and app.phase == "watching", "the replay")
    assert app.writer.episodes == 0 and app.index == 0 and "discarded" in app.message
    # Watched to its horizon this time: start 0's rollout is the file's first episode.
    _wait(lambda: len(app.outcomes) == 1, "the replayed rollout", timeout_s=120)
    (alone,) = app.outcomes
    assert alone.index == 0 and alone.takeover_step == -1 and alone.steps == HORIZON
    episode = open_dataset(app.writer.path).episode(0)
    assert episode.attrs["start_index"] == 0 and not episode.obs["expert"].any()
