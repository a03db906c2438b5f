"""Reading a dataset: its metadata and per-demo facts at once, each episode when asked."""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import h5py
import numpy as np

from pvp.dataset.episode import Episode
from pvp.dataset.hdf5 import READ_ERRORS, first_line, meta_from_attrs, not_dataset, open_h5
from pvp.dataset.scan import demo_attrs, describe_damage, scan_demos
from pvp.dataset.schema import DatasetMeta
from pvp.errors import DatasetError

log = logging.getLogger(__name__)


class DatasetReader:
    """Read access to a dataset; the file is opened only for the duration of each call.

    Only complete, readable demos are visible, by their index ``i`` in ``demo_<i>``
    (:attr:`indices`). A demo left incomplete by a crash is ignored; a damaged one (its arrays
    missing or unreadable) is listed in :attr:`damaged` and the rest are read.

    Args:
        path: The dataset file.
        verify: Also read every stored byte, to find damage inside the arrays (a chunk that
            no longer decompresses); without it only the demos' structure is checked.
    """

    def __init__(self, path: str | os.PathLike[str], verify: bool = False) -> None:
        self._path = Path(path)
        with open_h5(self._path, "r") as f:
            try:
                self._load(f, verify)
            except READ_ERRORS as exc:
                raise not_dataset(self._path, f"unreadable ({first_line(exc)})") from None

    def _load(self, f: h5py.File, verify: bool) -> None:
        """Read the metadata, episode lengths and masks from an open file."""
        data = f["data"]
        self._meta = meta_from_attrs(self._path, data.attrs)
        self._versions = json.loads(data.attrs.get("versions_json", "{}"))
        self._env_args = json.loads(data.attrs.get("env_args", "{}"))
        self._interventions = int(data.attrs.get("interventions", 0))
        scan = scan_demos(data, read_data=verify)
        if scan.partial:
            log.warning("%s: ignoring incomplete demos %s", self._path, list(scan.partial))
        if scan.damaged:
            log.warning("%s: not reading damaged %s", self._path, describe_damage(scan.damaged))
        self._indices, self._damaged = scan.good, scan.damaged
        groups = [data[f"demo_{i}"] for i in scan.good]
        self._lengths = tuple(int(g.attrs["num_samples"]) for g in groups)
        demos = [demo_attrs(self._path, g) for g in groups]
        self._placed = tuple(attrs.was_placed for attrs in demos)
        self._objects = tuple(attrs.object_name for attrs in demos)
        self._slots = tuple(attrs.slot or "" for attrs in demos)
        self._takeovers = tuple(attrs.expert_from for attrs in demos)
        masks = f.get("mask")
        self._masks = {
            key: tuple(s.decode() for s in masks[key][()])
            for key in (masks.keys() if isinstance(masks, h5py.Group) else ())
        }

    @property
    def path(self) -> Path:
        """The dataset file."""
        return self._path

    @property
    def meta(self) -> DatasetMeta:
        """The settings the data was collected with."""
        return self._meta

    @property
    def versions(self) -> dict[str, str]:
        """Package versions at creation time."""
        return dict(self._versions)

    @property
    def env_args(self) -> dict[str, Any]:
        """robomimic's env_args."""
        return dict(self._env_args)

    @property
    def num_episodes(self) -> int:
        """Number of complete, readable episodes."""
        return len(self._indices)

    @property
    def indices(self) -> tuple[int, ...]:
        """The ``i`` of every complete, readable ``demo_<i>``, in order (0, 1, ... unless a
        demo is damaged)."""
        return self._indices

    @property
    def damaged(self) -> Mapping[str, str]:
        """Why each damaged demo cannot be read, by name (``demo_<i>``)."""
        return self._damaged

    @property
    def lengths(self) -> tuple[int, ...]:
        """num_samples of each episode, in the order of :attr:`indices`."""
        return self._lengths

    @property
    def placed(self) -> tuple[bool, ...]:
        """Whether each episode ended with its object placed (see the module docstring), in
        the order of :attr:`indices`."""
        return self._placed

    @property
    def objects(self) -> tuple[str, ...]:
        """The object each episode placed ("" where the file does not say), in the order of
        :attr:`indices`."""
        return self._objects

    @property
    def slots(self) -> tuple[str, ...]:
        """Where each episode's object was picked up from (``slot_3``; "" where the file
        does not say), in the order of :attr:`indices`."""
        return self._slots

    @property
    def takeover_steps(self) -> tuple[int, ...]:
        """The step each episode's expert part starts at, in the order of :attr:`indices`: a
        correction's ``takeover_step`` (-1: the policy finished alone), 0 for other demos."""
        return self._takeovers

    def placed_indices(self) -> tuple[int, ...]:
        """Indices of the episodes that placed their object, in order.

        What a training loader reads by default: an unplaced demo shows a motion that did not
        end in a valid target.
        """
        return tuple(i for i, placed in zip(self._indices, self._placed, strict=True) if placed)

    @property
    def interventions(self) -> int:
        """Failed, discarded episodes counted during collection."""
        return self._interventions

    @property
    def masks(self) -> Mapping[str, tuple[str, ...]]:
        """Demo names per mask key, e.g. ``{"10_demos": ("demo_0", ...)}``."""
        return MappingProxyType(self._masks)

    def episode(self, i: int) -> Episode:
        """Load episode ``i`` (one of :attr:`indices`).

        Raises:
            DatasetError: ``demo_<i>`` is damaged.
            IndexError: There is no such episode.
        """
        if f"demo_{i}" in self._damaged:
            raise DatasetError(f"{self._path}: demo_{i} is damaged ({self._damaged[f'demo_{i}']})")
        if i not in self._indices:
            raise IndexError(
                f"no episode {i} in {self._path}: its episodes are {_ranges(self._indices)}"
            )
        with open_h5(self._path, "r") as f:
            try:
                g = f["data"][f"demo_{i}"]
                obs = {key: _frozen(g["obs"][key][()]) for key in g["obs"]}
                attrs = demo_attrs(self._path, g)
                actions, states = _frozen(g["actions"][()]), _frozen(g["states"][()])
            except (OSError, RuntimeError, KeyError) as exc:
                raise DatasetError(
                    f"{self._path}: demo_{i} is damaged ({first_line(exc)})"
                ) from None
        return Episode(
            index=i,
            actions=actions,
            states=states,
            obs=MappingProxyType(obs),
            attrs=attrs,
        )


def _ranges(indices: tuple[int, ...]) -> str:
    """``0-3, 5, 7-9`` for (0, 1, 2, 3, 5, 7, 8, 9); ``none`` for ()."""
    parts, start = [], None
    for k, i in enumerate(indices):
        if start is None:
            start = i
        if k + 1 == len(indices) or indices[k + 1] != i + 1:
            parts.append(str(i) if i == start else f"{start}-{i}")
            start = None
    return ", ".join(parts) or "none"


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.flags.writeable = False
    return arr


def open_dataset(path: str | os.PathLike[str], verify: bool = False) -> DatasetReader:
    """Open a dataset for reading (``verify``: see :class:`DatasetReader`).

    Raises:
        DatasetError: The file is missing, not HDF5, or not a pvp-workbench dataset.
    """
    return DatasetReader(path, verify)
