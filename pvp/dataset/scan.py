"""Which demos of a file are whole, left incomplete by a crash, or damaged."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import h5py

from pvp.dataset.attrs import EpisodeAttrs
from pvp.dataset.hdf5 import READ_ERRORS, first_line
from pvp.dataset.schema import REQUIRED_OBS
from pvp.errors import DatasetError


def demo_index(name: str) -> int | None:
    head, _, tail = name.partition("_")
    return int(tail) if head == "demo" and tail.isdigit() else None


@dataclass(frozen=True)
class DemoScan:
    """What the demos of a file are: whole, left incomplete by a crash, or damaged.

    Attributes:
        good: Indices of the complete, readable demos, sorted.
        partial: Names of demos without ``complete``: a crash mid-write.
        damaged: Why each complete demo that cannot be read is damaged, by name.
    """

    good: tuple[int, ...]
    partial: tuple[str, ...]
    damaged: Mapping[str, str]


def _demo_damage(group: h5py.Group, read_data: bool) -> str:
    """Why a complete demo cannot be read ("" if it can): its arrays' presence and shapes,
    and with ``read_data`` every stored byte (a damaged chunk fails to decompress)."""
    steps = int(group.attrs["num_samples"])
    arrays = {"actions": group["actions"], "states": group["states"]}
    arrays.update({f"obs/{key}": group["obs"][key] for key in REQUIRED_OBS})
    for name, ds in arrays.items():
        if not isinstance(ds, h5py.Dataset) or ds.ndim < 1 or ds.shape[0] != steps:
            return f"{name} does not have its {steps} steps"
    if read_data:
        for ds in arrays.values():
            ds[()]
    return ""


def scan_demos(data: h5py.Group, read_data: bool = False) -> DemoScan:
    """Sort the demos of ``data`` into good, partial and damaged ones."""
    good, partial, damaged = [], [], {}
    for name in data:
        i = demo_index(name)
        if i is None:
            continue
        try:
            group = data[name]
            if not bool(group.attrs.get("complete", False)):
                partial.append(name)
                continue
            why = _demo_damage(group, read_data)
        except READ_ERRORS as exc:
            why = f"unreadable ({first_line(exc)})"
        if why:
            damaged[name] = why
        else:
            good.append(i)
    return DemoScan(tuple(sorted(good)), tuple(partial), MappingProxyType(damaged))


def describe_damage(damaged: Mapping[str, str]) -> str:
    names = sorted(damaged, key=demo_index)
    return ", ".join(f"{name} ({damaged[name]})" for name in names)


def demo_attrs(path: Path, group: h5py.Group) -> EpisodeAttrs:
    """A demo's attributes: the one place a file's are read.

    Raises:
        DatasetError: One of them does not hold what its name does (one line naming it).
    """
    try:
        return EpisodeAttrs.from_stored(group.attrs)
    except DatasetError as exc:
        raise DatasetError(f"{path}: {group.name.rpartition('/')[2]} has {exc}") from None
