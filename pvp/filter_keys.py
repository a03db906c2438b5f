"""robomimic filter keys: the ``mask/`` datasets that name subsets of a file's demos.

robomimic reads ``mask/<key>`` as an array of demo names (byte strings), the way its
``create_hdf5_filter_key`` writes them, when a loader is given the key
(``SequenceDataset(filter_by_attribute=key)``, ``config.train.hdf5_filter_key``). Every
dataset written here keeps two kinds up to date as episodes are appended:

- ``<N>_demos``: the first N placed demos, in file order, for N = 2, 4, 8, ... up to the
  number of placed demos. These are the nested subsets a study trains on: ``train --demos N``
  and ``compare --sizes`` take the first N placed demos, and read this key when it is there.
  A ``<N>_demos`` key of another N (from :meth:`pvp.dataset.DatasetWriter.write_masks`) is
  kept right the same way.
- ``placed``: every placed demo (an unplaced demo shows a motion that missed its target).

The keys are rewritten only where their contents change, so appending an episode touches at
most ``placed`` and one new ``<N>_demos``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import h5py
import numpy as np

from pvp.errors import DatasetError

MASK_GROUP = "mask"
PLACED_KEY = "placed"
_SUBSET_SUFFIX = "_demos"
SMALLEST_STUDY_SIZE = 2  # the ci preset's smallest size; every preset's sizes are powers of two


def subset_key(n: int) -> str:
    """The filter key of the first ``n`` placed demos: ``"<n>_demos"``."""
    return f"{int(n)}{_SUBSET_SUFFIX}"


def subset_size(key: str) -> int | None:
    """N of a ``"<N>_demos"`` key; None for any other key."""
    head, suffix, tail = key.partition("_")
    if f"{suffix}{tail}" != _SUBSET_SUFFIX or not head.isdigit() or int(head) < 1:
        return None
    return int(head)


def study_sizes(placed: int) -> tuple[int, ...]:
    """The subset sizes written for a file with ``placed`` placed demos: 2, 4, 8, ...
    up to ``placed``."""
    sizes, n = [], SMALLEST_STUDY_SIZE
    while n <= placed:
        sizes.append(n)
        n *= 2
    return tuple(sizes)


def wanted_keys(placed: Sequence[str], present: Iterable[str]) -> dict[str, tuple[str, ...]]:
    """What ``mask/`` should hold: each managed key with its demo names.

    Args:
        placed: Names of the placed demos, in file order.
        present: Keys the file holds now (their ``<N>_demos`` sizes are kept up to date too).
    """
    sizes = set(study_sizes(len(placed)))
    sizes.update(n for n in map(subset_size, present) if n is not None and n <= len(placed))
    wanted = {subset_key(n): tuple(placed[:n]) for n in sorted(sizes)}
    if placed:
        wanted[PLACED_KEY] = tuple(placed)
    return wanted


def _stored(mask: h5py.Group, key: str) -> tuple[str, ...] | None:
    entry = mask.get(key)
    if not isinstance(entry, h5py.Dataset):
        return None
    return tuple(name.decode() for name in entry[()])


def _write(mask: h5py.Group, keys: Mapping[str, Sequence[str]]) -> None:
    for key, names in keys.items():
        if _stored(mask, key) == tuple(names):
            continue  # unchanged: leave the bytes where they are
        if key in mask:
            del mask[key]
        mask.create_dataset(key, data=np.array([name.encode() for name in names], dtype="S"))


def update(f: h5py.File, placed: Sequence[str]) -> None:
    """Bring the managed filter keys of an open file in line with its placed demos.

    A ``<N>_demos`` key with more demos than the file's placed ones, or a ``placed`` key of a
    file with none, names demos that are not there (a resume dropped them) and is removed.

    Args:
        f: The dataset, open for writing.
        placed: Names of its placed demos, in file order.
    """
    mask = f.get(MASK_GROUP)
    present = list(mask.keys()) if isinstance(mask, h5py.Group) else []
    wanted = wanted_keys(placed, present)
    stale = [
        key
        for key in present
        if (key == PLACED_KEY or subset_size(key) is not None) and key not in wanted
    ]
    if not wanted and mask is None:
        return
    mask = f.require_group(MASK_GROUP)
    for key in stale:
        del mask[key]
    _write(mask, wanted)


def check_subset_sizes(sizes: Iterable[int], placed: int) -> list[int]:
    """The sizes as ints, each checked to be in [1, ``placed``].

    Raises:
        DatasetError: A size is not an integer, or not in that range.
    """
    checked = []
    for n in sizes:
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool):
            raise DatasetError(f"mask sizes must be integers, got {n!r}")
        if not 1 <= n <= placed:
            raise DatasetError(f"mask size {n} must be in [1, {placed}] (the placed demos written)")
        checked.append(int(n))
    return checked


def write_subsets(f: h5py.File, placed: Sequence[str], sizes: Iterable[int]) -> None:
    """Write ``<N>_demos`` for each of ``sizes`` (the first N placed demos), replacing old ones.

    Raises:
        DatasetError: A size fails :func:`check_subset_sizes`; nothing is written then.
    """
    checked = check_subset_sizes(sizes, len(placed))
    _write(f.require_group(MASK_GROUP), {subset_key(n): placed[:n] for n in checked})
