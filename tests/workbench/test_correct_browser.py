"""Correcting a policy in headless chromium with real mouse events: ``correct`` on a ci policy,
Take over clicked mid-rollout, the handle dragged, Stop and save, the file read back and
trained on beside PvP demos; the keys T and D, and buttons that stay put."""

from __future__ import annotations

import _thread
import hashlib
import json
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import workbench.correct_app
import workbench.server
from pvp.dataset import open_dataset
from pvp.policy.checkpoint import read_meta
from pvp.se3 import quat_to_matrix
from tests.policy.conftest import train_ci_run
from tests.workbench.conftest import free_port
from tests.workbench.test_browser import SETTLE_S, _button_tops, _drag_red_arrow
from workbench.browser import HeadlessBrowser, chromium_available
from workbench.cli import main
from workbench.commands import DiscardCmd, TakeOverCmd
from workbench.correct_view import CorrectView

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not chromium_available(), reason="Debian's chromium is not installed"),
]


WAIT_MS = SETTLE_S * 1000  # the page's waits: conditions, with a guard for a busy machine


def _wait(predicate, what: str, timeout_s: float = SETTLE_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("correct_browser")
    # A ten-step mixture keeps the gripper closed to the horizon; a ten-step flow head opens
    # it within about 7 steps, ending each rollout before a person could take it over.
    return train_ci_run(folder, head="gmm")


class _Person:
    """What a person at the page does, on a thread of its own while ``correct`` runs: take
    over, drag the handle's red arrow, Stop and save; then Ctrl-C."""

    def __init__(self, apps: list, port: int, shot: Path) -> None:
        self.apps, self.port, self.shot = apps, port, shot
        self.error: BaseException | None = None
        self.moved = np.zeros(3)
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        try:
            _wait(lambda: self.apps and self.apps[0].ready.is_set(), "the app")
            self._correct(self.apps[0])
        except BaseException as exc:  # re-raised by the test once the command has ended
            self.error = exc
        finally:
            _thread.interrupt_main()  # Ctrl-C: the command says what it kept

    def _correct(self, app) -> None:
        with HeadlessBrowser() as browser:
            page = browser.page
            url = f"http://127.0.0.1:{self.port}"
            browser.open(url, ready_button="Take over", timeout_s=SETTLE_S)
            take_over = page.get_by_role("button", name="Take over", exact=True)
            _wait(lambda: take_over.is_enabled() and app.step >= 2, "a rollout under way")
            take_over.click(timeout=WAIT_MS)
            _wait(lambda: app.session is not None, "the takeover")
            page.get_by_text("Correcting").wait_for(timeout=WAIT_MS)
            hand = app.scene.tcp_pose()[:3, 3]
            self._drag(page, app, hand)
            self.moved = app.scene.tcp_pose()[:3, 3] - hand
            browser.screenshot(self.shot)
            browser.click_button("Stop and save", timeout_s=SETTLE_S)
            _wait(lambda: app.outcomes or app.confirming, "the judgement")
            if not app.outcomes:  # held in the air: the second press keeps it as unplaced
                page.get_by_text("press it again").wait_for(timeout=WAIT_MS)
                browser.click_button("Stop and save", timeout_s=SETTLE_S)
            page.get_by_text("saved demo_").wait_for(timeout=WAIT_MS)

    @staticmethod
    def _drag(page, app, hand: np.ndarray, tries: int = 3) -> None:
        """Drag the red arrow until the arm has followed it 2 cm (a drag that misses the
        arrow on a busy page is made again, as a person would)."""
        (client,) = app.view._server.get_clients().values()
        for _ in range(tries):
            handle, wxyz = np.array(app.view.handle.position), np.array(app.view.handle.wxyz)
            axis = quat_to_matrix(wxyz)[:, 0]
            _drag_red_arrow(page, client, handle, wxyz, pixels=50, hold_s=0.5)
            deadline = time.monotonic() + SETTLE_S  # the arm follows at the app's pace
            while time.monotonic() < deadline:
                if np.dot(app.scene.tcp_pose()[:3, 3] - hand, axis) > 0.02:
                    return
                time.sleep(0.1)
        raise AssertionError(f"the arm did not follow {tries} drags of the handle")


def test_take_over_drag_and_save_a_correction_in_the_browser(
    ckpt, tmp_path, monkeypatch, capsys
) -> None:
    apps: list = []

    class SeenApp(workbench.correct_app.CorrectApp):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            apps.append(self)

    monkeypatch.setattr(workbench.correct_app, "CorrectApp", SeenApp)
    out, port = tmp_path / "fixes.hdf5", free_port()
    person = _Person(apps, port, tmp_path / "takeover.png")
    # Ctrl-C must raise in this process, whatever the test run inherited.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        person.thread.start()
        args = ["correct", "--ckpt", str(ckpt), "--out", str(out), "--port", str(port)]
        code = main([*args, "--rollouts", "3", "--horizon", "150"])
    finally:
        signal.signal(signal.SIGINT, previous)
        person.thread.join(timeout=30)
    if person.error is not None:
        raise person.error
    assert code == 130
    err = capsys.readouterr().err
    assert f"{out} keeps" in err and "rerun with --resume" in err, err
    data = open_dataset(out)
    assert data.meta.source == "correction" and data.meta.teacher == "human"
    episodes = [data.episode(i) for i in range(data.num_episodes)]
    taken = [e for e in episodes if e.attrs["takeover_step"] >= 0]
    assert len(taken) == 1 and taken[0] is episodes[-1]  # earlier ones: the policy alone
    corrected = taken[0]
    at = int(corrected.attrs["takeover_step"])
    assert at > 0 and corrected.attrs["trigger"] == "person"
    expert = corrected.obs["expert"][:, 0]
    assert not expert[:at].any() and expert[at:].all() and len(expert) > at
    assert np.linalg.norm(person.moved) > 0.02
    ee = corrected.obs["ee_pose"]
    assert np.linalg.norm(ee[-1, :3] - ee[at, :3]) > 0.01  # the person's part holds the drag
    _train_on_pvp_demos_and(out, corrected.index, ckpt.parent / "d.hdf5", tmp_path / "mixed")


def _train_on_pvp_demos_and(fixes: Path, index: int, pvp: Path, run: Path) -> None:
    """``train --data PVP --data FIXES`` on the saved correction: policy.json names the
    correction's episode as trained on, and the run's digest covers both files."""
    args = ["train", "--data", f"{pvp}:3", "--data", f"{fixes}:1", "--preset", "ci"]
    # The person held the plate in the air: an unplaced correction trains only when asked.
    assert main([*args, "--steps", "4", "--include-unplaced", "--out", str(run)]) == 0
    meta = read_meta(run)
    first, second = meta.data
    assert (first.source, len(first.selection.train)) == ("pvp", 3)
    assert (second.source, second.teacher) == ("correction", "human")
    # The episode the person corrected, not the rollouts the policy finished alone.
    assert second.selection.train == (index,) and second.demos == 1
    assert meta.train_demos == 4 and meta.spec.segment == "expert"
    pairs = [[3, first.sha256], [1, second.sha256]]
    assert meta.spec.demos_sha256 == hashlib.sha256(json.dumps(pairs).encode()).hexdigest()
    assert first.sha256 != second.sha256


def test_the_key_and_the_steering_browser_take_over_only_while_watching_buttons_stay_put(
    server, toy_model
) -> None:
    view = CorrectView(server, toy_model)
    names = ("Take over", "Stop and save", "Discard", "Open gripper")
    with HeadlessBrowser() as browser:
        page = browser.page
        browser.open(f"http://127.0.0.1:{server.get_port()}", ready_button="Take over")
        before = _button_tops(page, names)
        page.keyboard.press("t")  # between rollouts: the keys do nothing
        page.keyboard.press("d")
        view.set_phase("watching", "Rollout 16 of 16, step 100; T takes over")
        page.get_by_text("Rollout 16 of 16, step 100").wait_for(timeout=10000)
        assert _button_tops(page, names) == before
        page.get_by_role("button", name="Take over", exact=True).wait_for(timeout=5000)
        _wait(lambda: page.get_by_role("button", name="Take over").is_enabled(), "enabled")
        page.keyboard.press("t")
        _wait(lambda: not view.commands.empty(), "the key's command", timeout_s=10)
        assert view.commands.get_nowait() == TakeOverCmd() and view.commands.empty()
        # A second browser watches: its Take over does nothing but say so.
        second = browser.new_page()
        second.goto(f"http://127.0.0.1:{server.get_port()}")
        second.get_by_text("watching; another browser steers the arm").wait_for(timeout=30000)
        second.get_by_role("button", name="Take over", exact=True).click(timeout=30000)
        second.get_by_text("press Take control first").wait_for(timeout=10000)
        time.sleep(1.0)
        assert view.commands.empty()
        view.set_phase("correcting", "100 steps; Stop and save once placed")
        view.set_status(
            "rollout 1 of 3; recording, 12 steps; 0 rollouts saved (0 taken over); plate_1 "
            "is not placed (it is still held between the fingers): guide it on and press Stop "
            "and save once placed, or press it again to keep it as an unplaced correction"
        )
        page.get_by_text("press it again").wait_for(timeout=10000)
        assert _button_tops(page, names) == before
        _wait(lambda: page.get_by_role("button", name="Discard").is_enabled(), "Discard enabled")
        page.keyboard.press("d")
        _wait(lambda: not view.commands.empty(), "the key's command", timeout_s=10)
        assert view.commands.get_nowait() == DiscardCmd() and view.commands.empty()
