"""The teach app's Reset honours the plate and slot chosen; a killed session keeps saved demos."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pvp.dataset import DatasetMeta, open_dataset
from pvp.sim.placement import placement_status
from pvp.sim.scene import build_scene
from teleop.start import slot_of
from tests.processes import spawn
from workbench.browser import HeadlessBrowser, chromium_available
from workbench.commands import ResetCmd
from workbench.teach_app import TeachApp
from workbench.teach_view import TeachView

from .conftest import free_port

ROOT = Path(__file__).resolve().parents[2]


def _wait(predicate, timeout_s: float = 30.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def test_reset_puts_the_chosen_plate_in_the_chosen_slot(server, tmp_path) -> None:
    scene = build_scene()
    plates = [n for n, o in scene.objects.items() if o.category == "plate"]
    view = TeachView(server, scene.model, plates, [s.name for s in scene.slots])
    meta = DatasetMeta("kinesthetic", "human", "dishrack", False, 0, {})
    app = TeachApp(scene, view, tmp_path / "human.hdf5", meta)
    stop = threading.Event()
    thread = threading.Thread(target=app.run, args=(stop,), daemon=True)
    thread.start()
    try:
        assert app.ready.wait(60) and app.error is None
        # blue_plate starts in slot_3; slot_5 is free. Then red_plate into slot_3, where
        # blue_plate stood at the reset: the two swap.
        for plate, slot in (("blue_plate", "slot_5"), ("red_plate", "slot_3")):
            view.commands.put(ResetCmd(plate=plate, slot=slot))
            _wait(lambda p=plate: app.start is not None and app.start.object_name == p, what=plate)
            assert app.start.home == slot, app.message
            goal = app.start.object_goal[:3, 3]
            centre = next(s.center for s in scene.slots if s.name == slot)
            assert abs(goal[1] - centre[1]) < scene.slots[0].half_width
            assert f"from {slot}" in app.message
        stop.set()
        thread.join(timeout=10)
        # The plate that stood in slot_3 now stands where red_plate came from (slot_6).
        assert slot_of(app.scene, "blue_plate") == "slot_6"
        assert placement_status(scene, "blue_plate").success
    finally:
        stop.set()
        thread.join(timeout=10)
    assert app.error is None


@pytest.mark.browser
@pytest.mark.skipif(not chromium_available(), reason="Debian's chromium is not installed")
def test_closing_the_browser_and_killing_the_session_mid_recording_keeps_saved_demos(
    tmp_path,
) -> None:
    out = tmp_path / "human.hdf5"
    port = free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="egl")
    cmd = [sys.executable, "-m", "workbench.cli", "teach", "--out", str(out)]
    proc = spawn(
        [*cmd, "--port", str(port)],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        url = f"http://127.0.0.1:{port}"
        with HeadlessBrowser() as browser:
            deadline = time.monotonic() + 90
            while True:  # the process builds the scene before it serves the page
                try:
                    browser.open(url, timeout_s=10)
                    break
                except Exception:
                    assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
                    assert time.monotonic() < deadline, "the teach view never came up"
                    time.sleep(1.0)
            # First demo: record a second holding still, open the gripper, save. The plate
            # dropped in the air is unplaced, so the first press asks and the second keeps it.
            browser.click_button("Record")
            time.sleep(1.5)
            browser.click_button("Open gripper")
            time.sleep(1.0)
            browser.click_button("Stop and save")
            browser.click_button("Stop and save")
            _wait(lambda: out.exists() and _episodes(out) == 1, what="the first demo on disk")
            first = open_dataset(out).episode(0)
            # Second demo: start recording, then the browser goes away mid-demo.
            browser.click_button("Record")
            time.sleep(1.5)
        time.sleep(0.5)
        if proc.poll() is not None:
            output = proc.stdout.read() if proc.stdout else ""
            raise AssertionError(f"closing the browser must not end the session:\n{output}")
        proc.send_signal(signal.SIGKILL)  # and then the session dies mid-recording
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    ds = open_dataset(out)  # the file opens
    assert ds.num_episodes == 1 and ds.meta.teacher == "human"
    kept = ds.episode(0)
    np.testing.assert_array_equal(kept.actions, first.actions)
    np.testing.assert_array_equal(kept.obs["wrist_rgb"], first.obs["wrist_rgb"])
    assert kept.actions.shape[0] >= 5 and kept.actions[-1, 6] == 0.0


def _episodes(path: Path) -> int:
    try:
        return open_dataset(path).num_episodes
    except Exception:  # being written right now
        return 0
