"""SVG screenshots of every tab at 100x30, driven by Textual's pilot (for the docs).

python -m workbench.tui.screenshots WORKDIR OUT_FOLDER

WORKDIR is the app's working folder (its datasets fill the Datasets tab, the studies in
WORKDIR/train and WORKDIR/report the Train and Compare tabs); the Collect shot adds 3
episodes to WORKDIR/data/screenshot.hdf5 (cancelled after the first) and the Teach shot
serves the teach view on a free port, so use a scratch folder.
"""

from __future__ import annotations

import asyncio
import socket
import sys
from pathlib import Path

import pvp  # noqa: F401  (MUJOCO_GL before mujoco)
from pvp.dataset import open_dataset
from workbench.tui.app import WorkbenchApp

SIZE = (100, 30)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _until(pilot, done, seconds: float = 300.0) -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + seconds
    while not done() and loop.time() < deadline:
        await pilot.pause(0.1)


async def take(workdir: Path, out: Path) -> list[Path]:
    """Drive the app through its tabs and save one SVG per tab into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    app = WorkbenchApp(workdir)
    shots = []

    def shot(name: str) -> None:
        shots.append(Path(app.save_screenshot(f"tui_{name}.svg", str(out))))

    async with app.run_test(size=SIZE) as pilot:
        await _until(pilot, lambda: app.query_one("#scene").objects != ())
        await pilot.pause(1.0)
        shot("scene")

        await pilot.press("f2")
        app.query_one("#teach-port").value = str(_free_port())
        teach = app.query_one("#teach")
        await pilot.press("ctrl+r")
        await _until(pilot, lambda: teach.teach_app is not None and teach.teach_app.ready.is_set())
        await pilot.pause(1.0)
        shot("teach")
        await pilot.press("ctrl+r")
        await _until(pilot, lambda: teach.job is None)

        await pilot.press("f3")
        collect = app.query_one("#collect")
        target = workdir / "data/screenshot.hdf5"
        held = open_dataset(target).num_episodes if target.exists() else 0
        app.query_one("#collect-out").value = "data/screenshot.hdf5"
        app.query_one("#collect-episodes").value = str(held + 3)
        app.query_one("#collect-resume").value = True
        await pilot.press("ctrl+r")
        await _until(pilot, lambda: collect.last is not None and collect.last.episodes >= 1)
        shot("collect")
        await pilot.press("escape")
        await _until(pilot, lambda: collect.job is None)

        await pilot.press("f4")
        await pilot.pause(1.0)
        shot("datasets")

        for key, tab in (("f5", "train"), ("f6", "compare")):
            await pilot.press(key)
            await pilot.pause(1.0)
            shot(tab)
    return shots


if __name__ == "__main__":
    for path in asyncio.run(take(Path(sys.argv[1]), Path(sys.argv[2]))):
        print(f"wrote {path}")
