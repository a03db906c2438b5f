"""The Datasets tab's work: every dataset file under the working folder, summarised."""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

from pvp.errors import DatasetError

log = logging.getLogger(__name__)

SUFFIXES = (".hdf5", ".h5")
SKIPPED_FOLDERS = frozenset({"__pycache__", "node_modules", "site-packages"})


@dataclass(frozen=True)
class DatasetRow:
    """One dataset file as the Datasets tab lists it.

    Attributes:
        path: The file.
        source: "pvp" or "kinesthetic".
        teacher: "none", "human" or "simulated".
        task: The scene.
        noise: Whether the place poses were noise-augmented.
        episodes: Complete episodes, placed or not.
        unplaced: Those that did not place their object.
        length_mean: Mean length of the placed demos (steps).
        length_std: Their standard deviation.
        interventions: Failed episodes counted during collection.
        lengths: Length of every placed demo, in order.
    """

    path: Path
    source: str
    teacher: str
    task: str
    noise: bool
    episodes: int
    unplaced: int
    length_mean: float
    length_std: float
    interventions: int
    lengths: tuple[int, ...]


def find_dataset_files(root: Path) -> list[Path]:
    """HDF5 files under ``root``, recursively, skipping hidden and package folders; sorted."""
    found = []
    for folder, subfolders, files in os.walk(root):
        subfolders[:] = sorted(
            d for d in subfolders if not d.startswith(".") and d not in SKIPPED_FOLDERS
        )
        found.extend(Path(folder) / f for f in files if f.endswith(SUFFIXES))
    return sorted(found)


def read_row(path: Path) -> DatasetRow:
    """Summarise one file (metadata and lengths only; no frames are read).

    Raises:
        DatasetError: The file is not a pvp-workbench dataset.
    """
    from pvp.dataset import open_dataset, summarize

    summary = summarize(path)
    reader = open_dataset(path)
    lengths = tuple(n for n, placed in zip(reader.lengths, reader.placed, strict=True) if placed)
    return DatasetRow(
        path,
        summary.source,
        summary.teacher,
        summary.task,
        summary.noise_augmented,
        summary.episodes,
        summary.unplaced,
        summary.length_mean,
        summary.length_std,
        summary.interventions,
        lengths,
    )


def scan(root: Path) -> list[DatasetRow]:
    """A row for every dataset under ``root``; other HDF5 files are left out (and logged)."""
    rows = []
    for path in find_dataset_files(root):
        try:
            rows.append(read_row(path))
        except DatasetError as exc:
            log.info("not listed: %s", exc)
    return rows
