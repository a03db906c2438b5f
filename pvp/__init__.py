"""PvP: placing demonstrations collected by reversing grasps, in a simulated MuJoCo world."""

import os

# EGL must be chosen before mujoco is imported anywhere; headless machines have no display.
os.environ.setdefault("MUJOCO_GL", "egl")
# Mesa's software renderer rasterizes on the calling thread: its tile threads cost more than
# they save on 128-pixel frames, and they contend with the other workers' for the cores.
os.environ.setdefault("LP_NUM_THREADS", "0")

__all__ = ["__version__"]
__version__ = "0.1.0"
