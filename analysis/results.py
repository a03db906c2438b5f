"""results.json: a study's settings, starts, datasets, run records and corrections, typed.

The file is written from a :class:`StudyResults` (:meth:`StudyResults.to_json`) and read back
into one (:func:`read_results`), here and nowhere else; the report, the charts and the
terminal app read its records' attributes. A file of another format, or a damaged one, is
refused in one line (:class:`~pvp.errors.DatasetError`).
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pvp.atomic import read_json
from pvp.errors import DatasetError

from .runs import RunRecord
from .settings import StudySettings

log = logging.getLogger(__name__)

FORMAT = "pvp-workbench-study/2"
RESULTS_FILE = "results.json"


@dataclass(frozen=True)
class StartsRecord:
    """The study's evaluation starts, as the report tells them.

    Attributes:
        file: The starts file, in the study's folder.
        sha256: Digest of the starts (:func:`analysis.starts.starts_digest`).
        count: How many.
        seed: The seed they were drawn with.
        objects: Each start's held object, in start order.
        homes: Where each was picked up from.
    """

    file: str
    sha256: str
    count: int
    seed: int
    objects: tuple[str, ...]
    homes: tuple[str, ...]

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data."""
        return dataclasses.asdict(self) | {"objects": list(self.objects), "homes": list(self.homes)}

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> StartsRecord:
        """Inverse of :meth:`to_json`."""
        return StartsRecord(
            str(data["file"]),
            str(data["sha256"]),
            int(data["count"]),
            int(data["seed"]),
            tuple(str(o) for o in data["objects"]),
            tuple(str(h) for h in data["homes"]),
        )


@dataclass(frozen=True)
class DatasetRecord:
    """What results.json says of a dataset (:func:`analysis.data.dataset_record` makes it).

    Attributes:
        label: Its name in the report.
        file: Its file (a collected one relative to the study's folder).
        given: Whether the user gave the file.
        source: ``"pvp"`` or ``"kinesthetic"``.
        teacher: Who taught it (``"none"`` for PvP).
        task: The scene it was recorded in.
        noise_augmented: Whether PvP collected it noise-augmented.
        seed: Its collection seed.
        episodes: Episodes the file holds.
        placed: Of those, the placed demos.
        interventions: Failed, discarded attempts while collecting.
        used_demos: The demos the largest policies trained on, by index.
        lengths: Their lengths in policy steps.
    """

    label: str
    file: str
    given: bool
    source: str
    teacher: str
    task: str
    noise_augmented: bool
    seed: int
    episodes: int
    placed: int
    interventions: int
    used_demos: tuple[int, ...]
    lengths: tuple[int, ...]

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data."""
        lists = {"used_demos": list(self.used_demos), "lengths": list(self.lengths)}
        return dataclasses.asdict(self) | lists

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> DatasetRecord:
        """Inverse of :meth:`to_json`."""
        return DatasetRecord(
            str(data["label"]),
            str(data["file"]),
            bool(data["given"]),
            str(data["source"]),
            str(data["teacher"]),
            str(data["task"]),
            bool(data["noise_augmented"]),
            int(data["seed"]),
            int(data["episodes"]),
            int(data["placed"]),
            int(data["interventions"]),
            tuple(int(i) for i in data["used_demos"]),
            tuple(int(n) for n in data["lengths"]),
        )


@dataclass(frozen=True)
class CorrectedRollout:
    """One rollout of a correction file, as the report tells it.

    Attributes:
        index: The correction start's index.
        object_name: The held plate.
        takeover_step: The step the corrector took over at (-1: the policy finished alone).
        trigger: The rule that fired ("" without a takeover).
        placed: Whether the plate ended placed.
    """

    index: int
    object_name: str
    takeover_step: int
    trigger: str
    placed: bool


@dataclass(frozen=True)
class CorrectionFile:
    """The corrections of one base policy.

    Attributes:
        seed: The base policy's training seed.
        base: The base run's key.
        file: The file, relative to the study's folder.
        rollouts: Its rollouts, in start order.
        usable: Its episodes the corrected run trains on.
    """

    seed: int
    base: str
    file: str
    rollouts: tuple[CorrectedRollout, ...]
    usable: int

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data."""
        return dataclasses.asdict(self) | {
            "rollouts": [dataclasses.asdict(r) for r in self.rollouts]
        }

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> CorrectionFile:
        """Inverse of :meth:`to_json`."""
        rollouts = tuple(
            CorrectedRollout(
                int(r["index"]),
                str(r["object_name"]),
                int(r["takeover_step"]),
                str(r["trigger"]),
                bool(r["placed"]),
            )
            for r in data["rollouts"]
        )
        return CorrectionFile(
            int(data["seed"]), str(data["base"]), str(data["file"]), rollouts, int(data["usable"])
        )


@dataclass(frozen=True)
class StudyResults:
    """The contents of results.json (format :data:`FORMAT`).

    Attributes:
        settings: What the study asked for.
        starts: Its evaluation starts.
        datasets: Its datasets, in report order.
        runs: Every run's record, in report order (arm, size, seed).
        corrections: The correction files, one per base policy (the corrections study's;
            none for the others, whose files hold no such entry).
        versions: Package versions of the process that wrote it.
    """

    settings: StudySettings
    starts: StartsRecord
    datasets: tuple[DatasetRecord, ...]
    runs: tuple[RunRecord, ...]
    corrections: tuple[CorrectionFile, ...] = ()
    versions: Mapping[str, str] = dataclasses.field(default_factory=dict)

    @property
    def study(self) -> str:
        """The study's kind (``compare``, ``noise``, ``sizes``, ``corrections``)."""
        return self.settings.study

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data, the format tag first; ``corrections`` only in the corrections
        study's, as files have always held it."""
        data: dict[str, Any] = {
            "format": FORMAT,
            "study": self.study,
            "settings": self.settings.to_json(),
            "starts": self.starts.to_json(),
            "datasets": [d.to_json() for d in self.datasets],
            "runs": [r.to_json() for r in self.runs],
        }
        if self.study == "corrections":
            data["corrections"] = [c.to_json() for c in self.corrections]
        return data | {"versions": dict(self.versions)}

    @staticmethod
    def from_json(data: Any, where: str = RESULTS_FILE) -> StudyResults:
        """Inverse of :meth:`to_json`.

        Raises:
            DatasetError: Another format, or a damaged file (one line).
        """
        found = data.get("format") if isinstance(data, dict) else None
        if found != FORMAT:
            raise DatasetError(
                f"{where} holds results of format {found}; this version reads {FORMAT}"
            )
        try:
            settings = StudySettings.from_json(data["settings"])
            if data["study"] != settings.study:
                raise ValueError(f"study {data['study']!r} with the settings of {settings.study!r}")
            return StudyResults(
                settings,
                StartsRecord.from_json(data["starts"]),
                tuple(DatasetRecord.from_json(d) for d in data["datasets"]),
                tuple(RunRecord.from_json(r) for r in data["runs"]),
                tuple(CorrectionFile.from_json(c) for c in data.get("corrections", ())),
                {str(k): str(v) for k, v in data["versions"].items()},
            )
        except DatasetError as exc:  # a run record's own line
            raise DatasetError(f"{where}: {exc}") from None
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"{where} is damaged ({type(exc).__name__}: {exc})") from None


def results_bytes(results: StudyResults) -> bytes:
    """results.json's bytes (the same for the same results)."""
    return json.dumps(results.to_json(), indent=1).encode()


def load_results(path: Path) -> StudyResults:
    """The results in ``path``.

    Raises:
        DatasetError: Unreadable, not JSON, of another format or damaged (one line).
    """
    data = read_json(path, "holds no results")
    return StudyResults.from_json(data, str(path))


def read_results(out: Path) -> StudyResults | None:
    """The results.json of the study in ``out``; None if there is none, or if it holds
    results this version does not read (a warning says why, in one line)."""
    path = Path(out) / RESULTS_FILE
    if not path.is_file():
        return None
    try:
        return load_results(path)
    except DatasetError as exc:
        log.warning("%s", exc)
        return None
