"""The study's evaluation starts: drawn once in the parent, stored, loaded by every run.

Every policy of a study faces the same list (paired comparisons). Drawing a start costs a
grasp and a retrieval (1-2 s), so the list is drawn once into ``<out>/starts.npz`` and kept
for reruns. Runs are keyed by the starts' content digest, not the file's bytes (an ``.npz``
carries the time it was written).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from pvp.evaluation.rollout import EvalStart
from pvp.evaluation.starts import load_starts, make_starts, save_starts

STARTS_FILE = "starts.npz"


def starts_digest(starts: Sequence[EvalStart]) -> str:
    """sha256 of every field of every start, in order."""
    digest = hashlib.sha256()
    for s in starts:
        head = f"{s.index}|{s.seed}|{s.object_name}|{s.home}|{','.join(s.taken)}|"
        digest.update(head.encode())
        digest.update(np.ascontiguousarray(s.state, dtype=np.float64).tobytes())
        digest.update(np.ascontiguousarray(s.target, dtype=np.float64).tobytes())
    return digest.hexdigest()


def study_starts(
    out: Path, task: str, count: int, seed: int, on_start: Callable[[int], None] | None = None
) -> tuple[Path, tuple[EvalStart, ...]]:
    """The starts file of the study in ``out`` and its starts: loaded if it holds ``count``
    starts, else drawn and written."""
    path = Path(out) / STARTS_FILE
    if path.exists():
        starts = load_starts(path)
        if len(starts) == count:
            if on_start is not None:
                on_start(count)
            return path, starts
    starts = make_starts(task, count, seed, on_start)
    save_starts(path, starts)
    return path, starts
