"""With no browser connected the teach app holds: a recording counts no steps until a page
opens again."""

from __future__ import annotations

import threading
import time

import pytest

from pvp.dataset import DatasetMeta
from pvp.sim.scene import build_scene
from workbench.browser import HeadlessBrowser, chromium_available
from workbench.teach_app import TeachApp
from workbench.teach_view import TeachView

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not chromium_available(), reason="Debian's chromium is not installed"),
]


def _wait(predicate, what: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def test_a_recording_holds_while_no_browser_is_connected(server, tmp_path) -> None:
    scene = build_scene()
    plates = [n for n, o in scene.objects.items() if o.category == "plate"]
    view = TeachView(server, scene.model, plates, [s.name for s in scene.slots])
    meta = DatasetMeta("kinesthetic", "human", "dishrack", False, 0, {})
    app = TeachApp(scene, view, tmp_path / "human.hdf5", meta)
    stop = threading.Event()
    thread = threading.Thread(target=app.run, args=(stop,), daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{server.get_port()}"
    try:
        assert app.ready.wait(60) and app.error is None
        with HeadlessBrowser() as browser:
            browser.open(url, timeout_s=30)
            browser.click_button("Record")
            _wait(lambda: app.session.steps_recorded >= 3, "the recording to count steps")
            browser.page.close()
            _wait(lambda: view.unattended, "the page's disconnect")
            time.sleep(0.3)  # a step batch under way when it went ends
            steps, sim_time = app.session.steps_recorded, app.world.time
            time.sleep(1.5)  # 7 steps at 5 Hz, were it running
            assert app.session.steps_recorded == steps
            assert app.world.time == sim_time
            page = browser.new_page()
            page.goto(url)
            _wait(lambda: app.session.steps_recorded >= steps + 3, "the recording to go on")
            assert app.session.recording
    finally:
        stop.set()
        thread.join(timeout=10)
    assert app.error is None
