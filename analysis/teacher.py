"""The kinesthetic demos of a study, from the simulated teacher.

The one place the analysis calls the teacher: :func:`teach_simulated` writes (or extends) a
dataset exactly as ``pvp-workbench teach --simulated`` does, same metadata and seed streams,
so a file from either can continue the other's.
"""

from __future__ import annotations

from pathlib import Path

from pvp.collection.config import CollectionConfig
from pvp.dataset import DatasetWriter
from pvp.tasks import DEFAULT_TASK
from teleop.start import teaching_meta
from teleop.teach_run import teach_simulated_chunks

# How the teacher's demos start, for the report (teleop.start.teaching_bundle).
TEACHER_START = "the simulated teacher's demos start from the same pick-up"


def teach_simulated(path: Path, episodes: int, seed: int, task: str = DEFAULT_TASK) -> int:
    """Extend ``path`` to ``episodes`` simulated-teacher demos; returns the demos it holds.

    An extension continues on the streams the seed tree derives from how far the file got
    (as ``teach --resume`` does): the demos already there stay the first ones, so nested
    subsets keep their meaning.
    """
    cfg = CollectionConfig(task=task, seed=seed)  # what ``teach --simulated`` picks up with
    with DatasetWriter(path, teaching_meta("simulated", cfg), resume=True) as writer:
        if episodes > writer.episodes:
            teach_simulated_chunks(writer, episodes, seed, task, cfg=cfg)
        return writer.episodes
