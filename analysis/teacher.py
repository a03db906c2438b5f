"""The kinesthetic demos of a study, from the simulated teacher.

The one place the analysis calls the teacher: :func:`teach_simulated` writes (or extends) a
dataset exactly as ``pvp-workbench teach --simulated`` does, same metadata and seeding, so a
file from either can continue the other's.
"""

from __future__ import annotations

from pathlib import Path

from pvp.dataset import DatasetMeta, DatasetWriter
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene
from teleop.simulated_teacher import collect_simulated

TEACH_RATE_HZ = 5.0  # the recorder's rate, stored with the data like ``teach`` stores it
# How the teacher's demos start, for the report (teleop.start.grasp_to_clearance).
TEACHER_START = (
    "the simulated teacher's demos start from the plate grasped in its slot by a reference "
    "rim grasp and carried to a fixed clearance pose above the rack plus N(0, 2.5 cm) per axis"
)


def teacher_meta(task: str, seed: int) -> DatasetMeta:
    """The metadata of a simulated teacher's dataset (what ``teach --simulated`` writes)."""
    config = {"task": task, "teacher": "simulated", "seed": seed, "rate_hz": TEACH_RATE_HZ}
    return DatasetMeta("kinesthetic", "simulated", task, False, seed, config)


def teach_simulated(path: Path, episodes: int, seed: int, task: str = "dishrack") -> int:
    """Extend ``path`` to ``episodes`` simulated-teacher demos; returns the demos it holds.

    An extension from ``k`` demos is seeded with ``seed + k`` (as ``teach --resume`` is):
    the demos already there stay the first ones, so nested subsets keep their meaning.
    """
    writer = DatasetWriter(path, teacher_meta(task, seed), resume=True)
    wanted = episodes - writer.episodes
    if wanted <= 0:
        return writer.episodes
    robot = SimRobot(build_scene())
    collect_simulated(robot, writer, wanted, seed + writer.episodes)
    return writer.episodes
