"""The teach view's camera from headless chromium: a View button brings its view back after an
orbit, and from the default view a grab on the red arrow's shaft moves the hand, never turns it."""

from __future__ import annotations

import queue
import time

import numpy as np
import pytest

from pvp.se3 import quat_to_matrix
from tests.workbench.test_browser import _all, _pixel
from workbench.browser import HeadlessBrowser, chromium_available
from workbench.commands import HandleCmd
from workbench.teach_view import HANDLE_OFFSET, VIEWS, TeachView

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not chromium_available(), reason="Debian's chromium is not installed"),
]

TCP = np.array([0.307, 0.0, 0.487])  # the scene's hand at home
DOWN = np.array([0.0, 1.0, 0.0, 0.0])  # the gripper pointing down


def _wait(predicate, what: str, timeout_s: float = 15.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def test_the_current_view_comes_back_after_an_orbit(server, toy_model) -> None:
    view = TeachView(server, toy_model, ["green_plate"], ["slot_0"])
    with HeadlessBrowser() as browser:
        browser.open(f"http://127.0.0.1:{server.get_port()}", timeout_s=30)
        (client,) = server.get_clients().values()
        page = browser.page
        page.get_by_role("button", name="oblique", exact=True).click()
        oblique = np.array(VIEWS["oblique"][0])
        _wait(lambda: np.allclose(client.camera.position, oblique, atol=1e-3), "the view")
        box = page.locator("canvas").first.bounding_box()
        x, y = box["x"] + 150, box["y"] + box["height"] - 150  # empty floor, no handle
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x + 200, y - 60, steps=20)
        page.mouse.up()
        _wait(lambda: np.linalg.norm(client.camera.position - oblique) > 0.1, "the orbit")
        page.get_by_role("button", name="oblique", exact=True).click()
        _wait(lambda: np.allclose(client.camera.position, oblique, atol=1e-3), "the view again")
    assert view.commands.empty()


def _grab_along(page, start, end) -> None:
    page.mouse.move(*start)
    page.mouse.down()
    page.mouse.move(*end, steps=15)
    page.mouse.up()


def _angle_deg(wxyz_a, wxyz_b) -> float:
    return float(np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(wxyz_a, wxyz_b)))))))


def test_a_grab_on_the_red_arrow_moves_the_hand_in_the_default_view(server, toy_model) -> None:
    view = TeachView(server, toy_model, ["green_plate"], ["slot_0"], tcp_position=TCP)
    view.set_handle_pose(TCP, DOWN)
    handle, axis = TCP + HANDLE_OFFSET, quat_to_matrix(DOWN)[:, 0]
    with HeadlessBrowser() as browser:
        browser.open(f"http://127.0.0.1:{server.get_port()}", timeout_s=30)
        (client,) = server.get_clients().values()
        time.sleep(3.0)  # software WebGL: the gizmo is drawn
        box = browser.page.locator("canvas").first.bounding_box()
        eye, look_at, fov = client.camera.position, client.camera.look_at, client.camera.fov
        # Metres from the handle along the shaft, short of where the blue ring crosses it.
        for reach in (0.05, 0.09, 0.13):
            grab = np.array(_pixel(handle + reach * axis, eye, look_at, fov, box))
            ahead = np.array(_pixel(handle + (reach + 0.05) * axis, eye, look_at, fov, box))
            along = (ahead - grab) / np.linalg.norm(ahead - grab)
            _grab_along(browser.page, grab, grab + 40 * along)
            time.sleep(1.0)
            moves = [c for c in _all(view.commands) if isinstance(c, HandleCmd)]
            assert moves, f"a grab {reach} m along the red arrow sent nothing"
            turned = max(_angle_deg(m.wxyz, DOWN) for m in moves)
            assert turned < 1.0, f"a grab {reach} m along the red arrow turned the hand {turned}"
            shift = np.subtract(moves[-1].position, TCP)
            assert np.dot(shift, axis) > 0.01, (reach, shift)
            view.set_handle_pose(TCP, DOWN)
            time.sleep(1.0)
            with pytest.raises(queue.Empty):
                view.commands.get_nowait()
