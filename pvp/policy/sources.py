"""What a run trains on: one or several dataset files of one world, and a count from each.

Files mix only when their demos mean the same thing: the same task, the same scene layout
(rack, table, physics, wrist camera: what the policy sees and acts in; the scene camera's
sensing errors only shape grasp planning) and the same action rate. A file that does not
state its scene or rate is not compared on it. Validation demos come from the first file.

One digest names the demos a run reads: each file's is the sha256 of its training and
validation demos (:func:`pvp.policy.data.read_demos`), and a run's ``demos_sha256`` is that of
its one file, or of the list of (count, digest) pairs when it has several.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from pvp.dataset import DatasetReader, open_dataset
from pvp.errors import ConfigError, DatasetError
from pvp.policy.data import DemoSelection, RawDemo, Segment, read_demos, select_demos

_SENSING = ("camera",)  # scene settings that shape grasp planning, not what the policy sees


@dataclass(frozen=True)
class DataPart:
    """One dataset file of a run and how many of its demos train.

    Attributes:
        path: The file (as given).
        demos: Training demos N taken from it (nested subsets).
    """

    path: str
    demos: int

    def __post_init__(self) -> None:
        if not isinstance(self.path, str) or not self.path:
            raise ConfigError("--data needs a dataset file, e.g. --data data/pvp.hdf5:32")
        n = self.demos
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"--demos must be a positive integer, got {n!r} for {self.path}")


def parse_data_option(text: str, demos: int | None) -> DataPart:
    """``--data FILE:N`` (N demos of FILE) or ``--data FILE`` (``--demos`` of it).

    Raises:
        ConfigError: No count in the option and no ``--demos``, or a count that is not a
            positive integer.
    """
    path, sep, count = text.rpartition(":")
    if sep and count.isdigit():
        return DataPart(path, int(count))
    if demos is None:
        raise ConfigError(f"--data {text} needs a count: --data {text}:N, or give --demos N")
    return DataPart(text, demos)


def scene_layout(scene: dict[str, Any]) -> dict[str, Any]:
    """The part of a stored scene a policy sees and acts in (sensing errors left out)."""
    return {k: v for k, v in scene.items() if k not in _SENSING}


def first_difference(a: Any, b: Any, prefix: str = "") -> str | None:
    """The first setting where two JSON values differ, as ``"rack.num_slots: 6 vs 10"``."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            found = first_difference(a.get(key), b.get(key), f"{prefix}{key}.")
            if found is not None:
                return found
        return None
    return None if a == b else f"{prefix.rstrip('.')}: {a} vs {b}"


def check_same_world(readers: Sequence[DatasetReader]) -> None:
    """Refuse files of different tasks, scene layouts or action rates, in one line.

    Raises:
        DatasetError: Two files' demos were recorded in different worlds or at other rates.
    """
    first = readers[0]
    for other in readers[1:]:
        a, b = first.meta, other.meta
        pair = f"{first.path} and {other.path}"
        if a.task != b.task:
            raise DatasetError(f"{pair} are of different tasks ({a.task}, {b.task}); mix one")
        scenes = a.scene, b.scene
        if None not in scenes:
            diff = first_difference(scene_layout(scenes[0]), scene_layout(scenes[1]))
            if diff is not None:
                raise DatasetError(f"{pair} were recorded in different scenes ({diff})")
        rates = a.rate_hz, b.rate_hz
        if None not in rates and abs(rates[0] - rates[1]) > 1e-9:
            raise DatasetError(
                f"{pair} hold actions at different rates ({rates[0]:g} Hz, {rates[1]:g} Hz)"
            )


@dataclass(frozen=True)
class PartRecord:
    """What ``policy.json`` says of one file a run trained on.

    Attributes:
        path: Absolute path of the file when trained.
        demos: Training demos taken from it.
        sha256: Digest of its training and validation demos.
        source: ``"pvp"``, ``"kinesthetic"`` or ``"correction"``.
        teacher: Who made the demos (``"none"`` for PvP).
        noise_augmented: Whether the place poses were perturbed.
        selection: Its training and validation demos.
    """

    path: str
    demos: int
    sha256: str
    source: str
    teacher: str
    noise_augmented: bool
    selection: DemoSelection

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data."""
        keys = ("path", "demos", "sha256", "source", "teacher", "noise_augmented")
        return {k: getattr(self, k) for k in keys} | {
            "train_demos": list(self.selection.train),
            "val_demos": list(self.selection.val),
            "selected_by": self.selection.source,
        }

    @staticmethod
    def from_json(data: dict[str, Any]) -> PartRecord:
        """Inverse of :meth:`to_json`."""
        selection = DemoSelection(
            tuple(int(i) for i in data["train_demos"]),
            tuple(int(i) for i in data["val_demos"]),
            str(data["selected_by"]),
        )
        return PartRecord(
            str(data["path"]),
            int(data["demos"]),
            str(data["sha256"]),
            str(data["source"]),
            str(data["teacher"]),
            bool(data["noise_augmented"]),
            selection,
        )


@dataclass(frozen=True)
class ReadParts:
    """The demos of every file of a run, read.

    Attributes:
        train: Training demos, file by file.
        val: Validation demos (the first file's).
        records: What ``policy.json`` says of each file.
        task: The files' task.
        scene: The first file's stored scene (None if it does not say).
        demos_sha256: The run's digest of the demos it reads.
    """

    train: tuple[RawDemo, ...]
    val: tuple[RawDemo, ...]
    records: tuple[PartRecord, ...]
    task: str
    scene: dict[str, Any] | None
    demos_sha256: str


def combined_digest(records: Sequence[PartRecord]) -> str:
    """A run's ``demos_sha256`` from its files' digests."""
    if len(records) == 1:
        return records[0].sha256
    pairs = [[r.demos, r.sha256] for r in records]
    return hashlib.sha256(json.dumps(pairs).encode()).hexdigest()


def read_parts(
    parts: Sequence[DataPart],
    val_demos: int,
    include_unplaced: bool = False,
    segment: Segment = "all",
) -> ReadParts:
    """Open, check and read every file of a run.

    Raises:
        DatasetError: A file is not a dataset, holds too few demos, or the files are of
            different worlds (:func:`check_same_world`).
        ConfigError: No file given, or one given twice.
    """
    if not parts:
        raise ConfigError("give at least one --data file")
    paths = [str(p.path) for p in parts]
    repeated = sorted({p for p in paths if paths.count(p) > 1})
    if repeated:
        raise ConfigError(f"--data {repeated[0]} is given twice; give each file once")
    readers = [open_dataset(p.path) for p in parts]
    check_same_world(readers)
    train, val, records = [], [], []
    for k, (reader, part) in enumerate(zip(readers, parts, strict=True)):
        sel = select_demos(
            reader, part.demos, val_demos if k == 0 else 0, include_unplaced, segment == "expert"
        )
        digest = hashlib.sha256()
        train += read_demos(reader, sel.train, digest)
        val += read_demos(reader, sel.val, digest)
        meta = reader.meta
        records.append(
            PartRecord(
                str(reader.path.resolve()),
                part.demos,
                digest.hexdigest(),
                meta.source,
                meta.teacher,
                meta.noise_augmented,
                sel,
            )
        )
    return ReadParts(
        tuple(train),
        tuple(val),
        tuple(records),
        readers[0].meta.task,
        readers[0].meta.scene,
        combined_digest(records),
    )
