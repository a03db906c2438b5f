"""timing.json: where a study's wall time went, as one typed record written and read here."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pvp.atomic import read_json
from pvp.errors import DatasetError

TIMING_FILE = "timing.json"


@dataclass(frozen=True)
class StudySeconds:
    """Seconds of wall time by phase (``collection_worker`` and the run phases summed over
    workers, the rest as the clock ran).

    Attributes:
        collection: Collecting the study's datasets.
        collection_worker: The collections' own time, summed over the workers.
        starts: Drawing the evaluation starts.
        runs: Training and evaluating every run.
        training: The runs' training, summed.
        evaluation: The runs' rollouts, summed.
        total: The whole study.
    """

    collection: float
    collection_worker: float
    starts: float
    runs: float
    training: float
    evaluation: float
    total: float


@dataclass(frozen=True)
class StudyTiming:
    """The contents of timing.json.

    Attributes:
        executor: What ran the work, in words ("a local process pool").
        workers: Its worker count.
        runs: The study's runs.
        cached_runs: Runs whose results an earlier invocation had left and were reused.
        seconds: The wall time by phase.
    """

    executor: str
    workers: int
    runs: int
    cached_runs: int
    seconds: StudySeconds

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data."""
        return dataclasses.asdict(self)

    @staticmethod
    def from_json(data: Any, where: str = TIMING_FILE) -> StudyTiming:
        """Inverse of :meth:`to_json`.

        Raises:
            DatasetError: A damaged file (one line).
        """
        try:
            seconds = StudySeconds(**{k: float(v) for k, v in data["seconds"].items()})
            counts = (int(data[k]) for k in ("workers", "runs", "cached_runs"))
            return StudyTiming(str(data["executor"]), *counts, seconds)
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"{where} is damaged ({type(exc).__name__}: {exc})") from None


def timing_bytes(timing: StudyTiming) -> bytes:
    """timing.json's bytes."""
    return json.dumps(timing.to_json(), indent=1).encode()


def load_timing(path: Path) -> StudyTiming:
    """The timing in ``path``.

    Raises:
        DatasetError: Unreadable, not JSON or damaged (one line).
    """
    return StudyTiming.from_json(read_json(path, "holds no timing"), str(path))
