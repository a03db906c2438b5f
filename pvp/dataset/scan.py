"""Which demos of a file are whole, left incomplete by a crash, or damaged."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import h5py

from pvp.dataset.hdf5 import READ_ERRORS, first_line
from pvp.dataset.schema import REQUIRED_OBS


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


def was_placed(attrs: h5py.AttributeManager) -> bool:
    """A demo's ``placed`` attribute, or in older files whether it recorded a target."""
    if "placed" in attrs:
        return bool(attrs["placed"])
    return any(str(attrs.get(key, "")) for key in ("placed_in", "placed_target"))


def attr_text(attrs: h5py.AttributeManager, *keys: str) -> str:
    """The first of ``keys`` a demo has, as text ("" if none): PvP demos name their object
    ``object``, kinesthetic ones ``plate``."""
    for key in keys:
        if key in attrs:
            value = attrs[key]
            return value.decode() if isinstance(value, bytes) else str(value)
    return ""
