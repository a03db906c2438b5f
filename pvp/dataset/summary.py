"""A dataset's headline numbers, and the lines ``pvp-workbench info`` prints of them."""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from pvp.dataset.reader import open_dataset
from pvp.dataset.scan import describe_damage


@dataclass(frozen=True)
class DatasetSummary:
    """Headline numbers of a dataset.

    Attributes:
        episodes: Complete episodes, placed or not.
        unplaced: Those of them that did not place their object.
        source: ``"pvp"`` or ``"kinesthetic"``.
        teacher: Who produced kinesthetic demos (``"none"`` for PvP).
        task: Task name.
        noise_augmented: Whether place poses were perturbed.
        length_mean: Mean num_samples of the placed episodes (0.0 without any).
        length_std: Population standard deviation of num_samples of the placed episodes
            (0.0 without any).
        interventions: Failed, discarded episodes.
        total_samples: Sum of num_samples over all episodes.
        damaged: Why each damaged demo cannot be read, by name (not counted above).
        by_object: Episodes per object, by name, sorted (episodes that do not say are left
            out).
        by_slot: Episodes per slot the object was picked up from, sorted by slot number.
    """

    episodes: int
    unplaced: int
    source: str
    teacher: str
    task: str
    noise_augmented: bool
    length_mean: float
    length_std: float
    interventions: int
    total_samples: int
    damaged: Mapping[str, str] = field(default_factory=dict)
    by_object: Mapping[str, int] = field(default_factory=dict)
    by_slot: Mapping[str, int] = field(default_factory=dict)


def _counts(values: Iterable[str]) -> dict[str, int]:
    """How often each non-empty value occurs, in natural order (slot_2 before slot_10)."""
    counts: dict[str, int] = {}
    for v in values:
        if v:
            counts[v] = counts.get(v, 0) + 1
    return {k: counts[k] for k in sorted(counts, key=_natural_key)}


def _natural_key(text: str) -> list[int | str]:
    """Sort key that orders the numbers in names by value: slot_2 before slot_10."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", text)]


def summarize(path: str | os.PathLike[str], verify: bool = False) -> DatasetSummary:
    """Summarise a dataset file (raises DatasetError like :func:`open_dataset`).

    Args:
        path: The file.
        verify: Read every stored byte, to find damage inside the arrays too (see
            :class:`DatasetReader`); without it only the demos' structure is checked.
    """
    r = open_dataset(path, verify)
    lengths = np.asarray(r.lengths, dtype=float)
    placed = lengths[np.asarray(r.placed, dtype=bool)]
    return DatasetSummary(
        episodes=r.num_episodes,
        unplaced=r.num_episodes - placed.size,
        source=r.meta.source,
        teacher=r.meta.teacher,
        task=r.meta.task,
        noise_augmented=r.meta.noise_augmented,
        length_mean=float(placed.mean()) if placed.size else 0.0,
        length_std=float(placed.std()) if placed.size else 0.0,
        interventions=r.interventions,
        total_samples=int(lengths.sum()),
        damaged=r.damaged,
        by_object=_counts(r.objects),
        by_slot=_counts(r.slots),
    )


def format_summary(s: DatasetSummary) -> str:
    """A few readable lines describing a :class:`DatasetSummary`."""
    attempts = s.episodes + s.interventions
    rate = (
        f" ({100.0 * s.interventions / attempts:.1f}% of {attempts} attempts)" if attempts else ""
    )
    lengths = (
        f"length of placed demos {s.length_mean:.2f} +- {s.length_std:.2f} steps"
        if s.episodes > s.unplaced
        else "no placed demos"
    )
    return "\n".join(
        [
            f"task {s.task}: source {s.source}, teacher {s.teacher}, "
            f"noise-augmented {'yes' if s.noise_augmented else 'no'}",
            f"episodes {s.episodes} ({s.episodes - s.unplaced} placed, {s.unplaced} unplaced), "
            f"samples {s.total_samples}, {lengths}",
            f"interventions {s.interventions}{rate}",
        ]
        + ([f"episodes by object: {_format_counts(s.by_object)}"] if s.by_object else [])
        + ([f"episodes by slot picked from: {_format_counts(s.by_slot)}"] if s.by_slot else [])
        + ([f"damaged, not read: {describe_damage(s.damaged)}"] if s.damaged else [])
    )


def _format_counts(counts: Mapping[str, int]) -> str:
    return ", ".join(f"{name} {n}" for name, n in counts.items())
