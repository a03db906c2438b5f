"""Real clicks and drags from headless chromium: commands reach the queue, the arm follows the
handle, one browser steers."""

from __future__ import annotations

import queue
import threading
import time

import cv2
import numpy as np
import pytest

from pvp.dataset import DatasetMeta
from pvp.se3 import quat_to_matrix
from pvp.sim.scene import build_scene
from workbench.browser import HeadlessBrowser, chromium_available
from workbench.commands import GripperCmd, HandleCmd, RecordCmd, StopSaveCmd
from workbench.teach_app import TeachApp
from workbench.teach_view import TeachView

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not chromium_available(), reason="Debian's chromium is not installed"),
]
SETTLE_S = 300.0  # a guard for a busy machine: the waits below end on a condition, not a time


def _next_command(q: queue.Queue, timeout_s: float = 5.0) -> object:
    deadline = time.monotonic() + timeout_s
    while True:
        cmd = q.get(timeout=max(0.01, deadline - time.monotonic()))
        if not isinstance(cmd, HandleCmd):  # a stray gizmo event is not a click
            return cmd


def test_clicks_reach_queue_and_screenshot_is_not_blank(server, toy_model, tmp_path) -> None:
    view = TeachView(server, toy_model, ["green_plate"], ["slot_0"])
    view.set_wrist_image(np.full((128, 128, 3), (200, 40, 40), dtype=np.uint8))
    url = f"http://127.0.0.1:{server.get_port()}"
    with HeadlessBrowser() as browser:
        browser.open(url, ready_button="Record", timeout_s=30)
        browser.click_button("Record")
        assert _next_command(view.commands) == RecordCmd()
        browser.click_button("Close gripper")
        assert _next_command(view.commands) == GripperCmd(closed=True)
        # The label round-trips to the page.
        browser.page.get_by_role("button", name="Open gripper", exact=True).wait_for(timeout=5000)
        browser.click_button("Stop and save")
        assert _next_command(view.commands) == StopSaveCmd()
        shot = browser.screenshot(tmp_path / "teach.png")
    pixels = cv2.imread(str(shot), cv2.IMREAD_COLOR)
    assert pixels is not None, "screenshot is not a readable PNG"
    pixels = pixels.astype(float)
    assert pixels.shape[0] > 100 and pixels.shape[1] > 100
    assert pixels.std() > 5.0, "screenshot is blank"


def _next_frames(page, frames: int = 2) -> None:
    """Return once the page has drawn ``frames`` more frames (what it shows is then on screen)."""
    page.evaluate(
        """(n) => new Promise((done) => {
            const next = (left) => left ? requestAnimationFrame(() => next(left - 1)) : done();
            next(n);
        })""",
        frames,
    )


def _look_from(page, client, eye: np.ndarray, look_at: np.ndarray) -> None:
    """Move the page's camera, and return once the page reports it there and has drawn it:
    a pointer aimed from that camera then lands where it aims, however slow the page is."""
    there = threading.Event()

    def at_eye(camera) -> bool:
        return np.allclose(camera.position, eye, atol=1e-3) and np.allclose(
            camera.look_at, look_at, atol=1e-3
        )

    # Already there: an earlier call saw the page take it (viser sends no camera it holds).
    if not at_eye(client.camera):
        client.camera.on_update(lambda camera: at_eye(camera) and there.set())
        client.camera.position, client.camera.look_at = eye, look_at
        assert there.wait(SETTLE_S), "the page never reported the camera it was given"
    _next_frames(page)


def _pixel(point, camera_position, look_at, fov: float, box: dict) -> tuple[float, float]:
    """Where a world point shows on the page, for a camera looking from ``camera_position`` at
    ``look_at`` with the world's z up and vertical field of view ``fov`` (radians)."""
    forward = np.subtract(look_at, camera_position)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = np.subtract(point, camera_position)
    x, y, z = d @ right, d @ up, d @ forward
    half = np.tan(fov / 2)
    aspect = box["width"] / box["height"]
    return (
        box["x"] + box["width"] / 2 * (1 + x / z / half / aspect),
        box["y"] + box["height"] / 2 * (1 - y / z / half),
    )


def test_dragging_the_handle_with_the_mouse_moves_the_arm(server, tmp_path) -> None:
    scene = build_scene()
    plates = [n for n, o in scene.objects.items() if o.category == "plate"]
    view = TeachView(server, scene.model, plates, [s.name for s in scene.slots])
    meta = DatasetMeta("kinesthetic", "human", "dishrack", False, 0, {})
    app = TeachApp(scene, view, tmp_path / "human.hdf5", meta)
    stop = threading.Event()
    thread = threading.Thread(target=app.run, args=(stop,), daemon=True)
    thread.start()
    try:
        assert app.ready.wait(60) and app.start is not None, app.message
        with HeadlessBrowser() as browser:
            browser.open(f"http://127.0.0.1:{server.get_port()}", timeout_s=60)
            (client,) = server.get_clients().values()
            handle = np.array(view.handle.position)
            axis = quat_to_matrix(np.array(view.handle.wxyz))[:, 0]  # the red arrow
            eye = handle + np.array([0.9, -0.9, 0.6])
            _look_from(browser.page, client, eye, handle)
            box = browser.page.locator("canvas").first.bounding_box()
            centre = _pixel(handle, eye, handle, client.camera.fov, box)
            grab = _pixel(handle + 0.2 * axis, eye, handle, client.camera.fov, box)
            along = np.subtract(grab, centre) / np.linalg.norm(np.subtract(grab, centre))
            start = scene.tcp_pose()[:3, 3]
            mouse = browser.page.mouse
            mouse.move(*grab)
            mouse.down()
            mouse.move(grab[0] + 50 * along[0], grab[1] + 50 * along[1], steps=15)
            mouse.up()
            deadline = time.monotonic() + 15
            while np.dot(scene.tcp_pose()[:3, 3] - start, axis) < 0.05:
                assert time.monotonic() < deadline, "the arm did not follow the handle"
                time.sleep(0.1)
        moved = scene.tcp_pose()[:3, 3] - start
        assert np.linalg.norm(moved - np.dot(moved, axis) * axis) < 0.02  # along that arrow
    finally:
        stop.set()
        thread.join(timeout=10)
    assert app.error is None


def test_a_second_browser_watches_until_it_takes_control(server, toy_model) -> None:
    view = TeachView(server, toy_model, ["green_plate"], ["slot_0"])
    url = f"http://127.0.0.1:{server.get_port()}"
    watching = "watching; another browser steers the arm"

    def button(page, name: str):
        return page.get_by_role("button", name=name, exact=True)

    with HeadlessBrowser() as browser:
        browser.open(url, timeout_s=30)
        first = browser.page
        second = browser.new_page()
        second.goto(url)
        second.get_by_text(watching).wait_for(timeout=30000)
        button(second, "Close gripper").click()
        second.get_by_text("press Take control first").wait_for(timeout=5000)
        button(first, "Record").click()
        assert _next_command(view.commands) == RecordCmd()  # the gripper click did nothing
        button(second, "Take control").click()
        first.get_by_text(watching).wait_for(timeout=5000)
        button(second, "Close gripper").click()
        assert _next_command(view.commands) == GripperCmd(closed=True)
        button(first, "Stop and save").click()
        button(second, "Stop and save").click()
        assert _next_command(view.commands) == StopSaveCmd()
        with pytest.raises(queue.Empty):
            _next_command(view.commands, timeout_s=1.0)


def _button_tops(page, names: tuple[str, ...], still: int = 3) -> dict[str, float]:
    """Where each named button's top edge is on the page, once the panel has stopped moving:
    the same over ``still`` readings, two drawn frames apart (frames, not a time, which a busy
    page may spend drawing nothing)."""

    def tops() -> dict[str, float]:
        out = {}
        for name in names:
            box = page.get_by_role("button", name=name, exact=True).bounding_box()
            assert box is not None, f"{name!r} is not on the page"
            out[name] = box["y"]
        return out

    last, same, deadline = tops(), 0, time.monotonic() + SETTLE_S
    while same < still:
        assert time.monotonic() < deadline, f"the panel kept moving: {last}"
        _next_frames(page)
        now = tops()
        same = same + 1 if now == last else 0
        last = now
    return last


def test_the_buttons_stay_put_while_the_status_and_roles_change(server, toy_model) -> None:
    view = TeachView(server, toy_model, ["green_plate"], ["slot_0"])
    names = ("Record", "Stop and save", "Discard", "Close gripper", "Reset scene")
    url = f"http://127.0.0.1:{server.get_port()}"
    wait_ms = SETTLE_S * 1000
    with HeadlessBrowser() as browser:
        browser.open(url, timeout_s=SETTLE_S)
        page = browser.page
        # The last of what a new page is sent: its role line, then the panel is whole.
        page.get_by_text("you steer the arm").wait_for(timeout=wait_ms)
        before = _button_tops(page, names)
        # What Stop and save on an unplaced demo shows, while the banner says recording.
        view.set_recording(True, 1234)
        view.set_status(
            "recording 1234 steps; 0 demos saved; green_plate is not placed (it is still held "
            "between the fingers, 12 cm above slot_3): press Stop and save again to keep it as "
            "an unplaced demo, or Discard"
        )
        page.get_by_text("press Stop and save again").wait_for(timeout=wait_ms)
        page.get_by_text("1234 steps; Stop and save").wait_for(timeout=wait_ms)
        assert _button_tops(page, names) == before
        # Another browser takes control: this page now shows its Take control button.
        second = browser.new_page()
        second.goto(url, timeout=wait_ms)
        second.get_by_role("button", name="Take control", exact=True).click(timeout=wait_ms)
        page.get_by_role("button", name="Take control", exact=True).wait_for(timeout=wait_ms)
        assert _button_tops(page, names) == before


def _drag_red_arrow(
    page, client, handle: np.ndarray, wxyz: np.ndarray, pixels: float, hold_s: float = 0.0
) -> None:
    """Drag the handle's red arrow by ``pixels`` on ``page``, seen from a fixed eye, holding
    the button down ``hold_s`` at the end as a hand does."""
    axis = quat_to_matrix(wxyz)[:, 0]
    eye = handle + np.array([0.9, -0.9, 0.6])
    _look_from(page, client, eye, handle)
    box = page.locator("canvas").first.bounding_box()
    centre = _pixel(handle, eye, handle, client.camera.fov, box)
    grab = _pixel(handle + 0.2 * axis, eye, handle, client.camera.fov, box)
    along = np.subtract(grab, centre) / np.linalg.norm(np.subtract(grab, centre))
    page.mouse.move(*grab)
    page.mouse.down()
    page.mouse.move(grab[0] + pixels * along[0], grab[1] + pixels * along[1], steps=15)
    time.sleep(hold_s)
    page.mouse.up()


def test_after_take_control_a_drag_starts_from_the_hand(server, toy_model) -> None:
    view = TeachView(server, toy_model, ["green_plate"], ["slot_0"])
    tcp = np.array([0.4, 0.0, 0.4])
    view.set_handle_pose(tcp, (0.0, 1.0, 0.0, 0.0))
    url = f"http://127.0.0.1:{server.get_port()}"
    with HeadlessBrowser() as browser:
        browser.open(url, timeout_s=30)
        second = browser.new_page()
        second.goto(url)
        second.get_by_text("watching; another browser steers the arm").wait_for(timeout=30000)
        watcher = server.get_clients()[max(server.get_clients())]
        handle, wxyz = np.array(view.handle.position), np.array(view.handle.wxyz)
        _drag_red_arrow(second, watcher, handle, wxyz, pixels=80, hold_s=1.0)  # it watches
        second.get_by_text("press Take control first").first.wait_for(timeout=5000)
        time.sleep(1.0)
        assert [c for c in _all(view.commands) if isinstance(c, HandleCmd)] == []
        second.get_by_role("button", name="Take control", exact=True).click()
        browser.page.get_by_text("watching; another browser steers the arm").wait_for(timeout=5000)
        _drag_red_arrow(second, watcher, handle, wxyz, pixels=20)
        deadline = time.monotonic() + 10
        moves: list[HandleCmd] = []
        while len(moves) < 5:
            assert time.monotonic() < deadline, "the drag sent no poses"
            moves += [c for c in _all(view.commands) if isinstance(c, HandleCmd)]
            time.sleep(0.1)
    # The first pose sent is a step from the hand, not from where the watcher left the handle.
    # Each pose is within the short drag's reach of the hand, none where the watcher left it.
    farthest = max(np.linalg.norm(np.subtract(m.position, tcp)) for m in moves)
    assert farthest < 0.1, moves


def _all(q: queue.Queue) -> list:
    items = []
    while True:
        try:
            items.append(q.get_nowait())
        except queue.Empty:
            return items
