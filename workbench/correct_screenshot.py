"""Take a screenshot of the correction view during a takeover with headless chromium (for the
README).

python -m workbench.correct_screenshot RUN docs/correct_view.png
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from pathlib import Path

import pvp  # noqa: F401  (MUJOCO_GL before mujoco)
from pvp.dataset import DatasetWriter
from pvp.evaluation.rollout import RolloutConfig
from pvp.policy.runner import LearnedPolicy
from pvp.sim.scene import build_scene
from teleop.correct_run import CorrectionSettings
from workbench.browser import HeadlessBrowser
from workbench.correct_app import CorrectApp
from workbench.correct_view import CorrectView
from workbench.screenshot import _dismiss_notifications, _free_port
from workbench.server import server_on_loopback, stop_server


def _close_toasts(browser: HeadlessBrowser) -> None:
    """Close viser's notices (the software-WebGL one comes late on a busy machine): press each
    notice's close button, however slowly the page answers pointer events."""
    _dismiss_notifications(browser)
    browser.page.evaluate(
        "document.querySelectorAll('[class*=Notification] button').forEach(b => b.click())"
    )
    time.sleep(1.0)


def take(ckpt: Path, out: Path, settle_s: float = 6.0) -> Path:
    """Play ``ckpt``'s correction rollouts in the browser, press Take over a second into one,
    and save a PNG of the view while the person has the arm."""
    import cv2

    policy, _ = LearnedPolicy.load(ckpt)
    settings = CorrectionSettings(rollouts=4, rollout=RolloutConfig(horizon=500), corrector="human")
    scene = build_scene()
    server = server_on_loopback("127.0.0.1", _free_port())
    stop = threading.Event()
    with (
        tempfile.TemporaryDirectory() as folder,
        DatasetWriter(Path(folder) / "unused.hdf5", settings.meta()) as writer,
    ):
        view = CorrectView(server, scene.model, tcp_position=scene.tcp_pose()[:3, 3])
        app = CorrectApp(scene, view, policy, writer, settings)
        thread = threading.Thread(target=app.run, args=(stop,), daemon=True)
        thread.start()
        try:
            app.ready.wait(60)
            with HeadlessBrowser(viewport=(1280, 800)) as browser:
                browser.open(f"http://127.0.0.1:{server.get_port()}", "Take over", 60)
                take_over = browser.page.get_by_role("button", name="Take over", exact=True)
                while app.phase != "watching" or app.step < 5 or not take_over.is_enabled():
                    time.sleep(0.1)  # a second into a rollout
                take_over.click(timeout=120_000)
                browser.page.get_by_text("Correcting").wait_for(timeout=30000)
                time.sleep(settle_s)  # software WebGL: let the meshes and the handle draw
                _close_toasts(browser)
                browser.screenshot(out)
        finally:
            stop.set()
            thread.join(timeout=10)
            stop_server(server)
    img = cv2.imread(str(out))
    cv2.imwrite(str(out), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="screenshot of the correction view")
    parser.add_argument("ckpt", type=Path, help="run folder made by train")
    parser.add_argument("out", type=Path, nargs="?", default=Path("docs/correct_view.png"))
    args = parser.parse_args()
    path = take(args.ckpt, args.out)
    print(f"wrote {path} ({path.stat().st_size // 1024} KB)")
