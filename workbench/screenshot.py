"""Take a screenshot of the teach view with headless chromium (for the README).

python -m workbench.screenshot docs/teach_view.png
"""

from __future__ import annotations

import socket
import sys
import threading
import time
from pathlib import Path

import pvp  # noqa: F401  (MUJOCO_GL before mujoco)
from pvp.dataset import DatasetMeta
from pvp.sim.scene import build_scene
from workbench.browser import HeadlessBrowser
from workbench.server import server_on_loopback, stop_server
from workbench.teach_app import TeachApp
from workbench.teach_view import TeachView


def _hide_notifications(browser: HeadlessBrowser) -> None:
    """Hide viser's toasts (headless Chromium renders WebGL in software and viser says so):
    a click on their close button does not land while the page is busy drawing the scene."""
    browser.page.add_style_tag(content="[class*='mantine-Notification'] { display: none; }")
    time.sleep(0.5)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def take(out: Path, settle_s: float = 6.0) -> Path:
    """Start the teach app on a free loopback port, load it headless, save a PNG."""
    import cv2

    scene = build_scene()
    plates = [n for n, o in scene.objects.items() if o.category == "plate"]
    server = server_on_loopback("127.0.0.1", _free_port())
    stop = threading.Event()
    try:
        tcp = scene.tcp_pose()
        view = TeachView(
            server, scene.model, plates, [s.name for s in scene.slots], tcp_position=tcp[:3, 3]
        )
        meta = DatasetMeta("kinesthetic", "human", "dishrack", False, 0, {})
        app = TeachApp(scene, view, out.with_suffix(".unused.hdf5"), meta)
        thread = threading.Thread(target=app.run, args=(stop,), daemon=True)
        thread.start()
        app.ready.wait(60)
        with HeadlessBrowser(viewport=(1280, 800)) as browser:
            browser.open(f"http://127.0.0.1:{server.get_port()}", timeout_s=60)
            time.sleep(settle_s)  # software WebGL: let the meshes draw
            _hide_notifications(browser)
            browser.screenshot(out)
        stop.set()
        thread.join(timeout=10)
    finally:
        stop.set()
        stop_server(server)
    img = cv2.imread(str(out))
    cv2.imwrite(str(out), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    return out


if __name__ == "__main__":
    path = take(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/teach_view.png"))
    print(f"wrote {path} ({path.stat().st_size // 1024} KB)")
