"""Quitting right after the start: the tabs' start-up reads (the scene's objects, the datasets,
the studies, each importing MuJoCo, h5py, torch or SciPy first) do not hold the exit."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
READS = 4  # the scene's objects, the datasets' scan, the Train and Compare tabs' studies

QUIT_WHILE_THE_READS_HANG = f"""
import asyncio, os, sys, threading
guard = threading.Timer(900, os._exit, (3,))  # a start that hangs fails instead (exit code 3)
guard.daemon = True
guard.start()
import workbench.tui.datasets_tab as datasets_tab
import workbench.tui.scene_tab as scene_tab
import workbench.tui.study_pane as study_pane
from workbench.tui.app import WorkbenchApp

started = threading.Semaphore(0)
never = threading.Event()

def hangs(*args):  # a read that is still importing when the person quits
    started.release()
    never.wait()

scene_tab.list_objects = datasets_tab.scan = study_pane.stored_study = hangs

async def main():
    app = WorkbenchApp(sys.argv[1])
    async with app.run_test() as pilot:
        for _ in range({READS}):
            while not started.acquire(blocking=False):
                await pilot.pause(0.05)
        await pilot.press("ctrl+q")
    print("quit", flush=True)

asyncio.run(main())
"""


def test_quitting_does_not_wait_for_the_start_up_reads(tmp_path: Path) -> None:
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [sys.executable, "-c", QUIT_WHILE_THE_READS_HANG, str(tmp_path)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "quit", proc.stderr.read()  # the app has quit
        # Only the process's exit is left; the reads never end, so a wait for them is forever.
        proc.wait(timeout=300)  # a busy machine's guard: without the fix it waits forever
    except subprocess.TimeoutExpired:
        raise AssertionError("the app quit, but its process waits for the start-up reads") from None
    finally:
        proc.kill()
        proc.communicate()
    assert proc.returncode == 0
