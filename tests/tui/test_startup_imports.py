"""The terminal app starts light: MuJoCo, torch, SciPy, numba and the rest load in the jobs
and workers that use them, not when the app's module is imported (the first screen waits for
that import)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("mujoco", "torch", "scipy", "numba", "h5py", "cv2", "trimesh", "mink", "viser")
PLANNER = ("pvp.grasping.planner", "pvp.sim.scene", "analysis.sweep", "workbench.teach_app")

LOADED = f"""
import json, sys
import workbench.tui.app
from workbench.tui.app import WorkbenchApp
WorkbenchApp()
print(json.dumps([m for m in {HEAVY + PLANNER!r} if m in sys.modules]))
"""


def test_importing_the_app_loads_no_simulation_learning_or_statistics() -> None:
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(ROOT))
    proc = subprocess.run(
        [sys.executable, "-c", LOADED], env=env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == []
