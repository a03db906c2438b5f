"""A demonstration's attributes: one typed record, which the writer stores and the reader returns.

Each named field is an attribute some writer of demos sets; a demo that lacks it (another
source's, or one from an older file) holds None there. Any other scalar a caller adds is kept
in ``extra`` under its own name, so older files and new attributes keep reading. As a mapping
the record holds just the attributes the demo has, by their names in the file.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any

import h5py
import numpy as np

from pvp.dataset.schema import RESERVED_ATTRS, AttrValue
from pvp.errors import DatasetError

# The scalar kinds a named field may hold; an int is a float too, as Python counts numbers.
_ACCEPTS: dict[str, tuple[type, ...]] = {"str": (str,), "int": (int,), "float": (int, float)}


@dataclass(frozen=True, eq=False)
class EpisodeAttrs(Mapping[str, AttrValue]):
    """The attributes of one demo group (a mapping of the ones it has, by name).

    Attributes:
        object: The object placed (PvP demos and corrections).
        plate: The plate placed (kinesthetic demos and corrections name their object so).
        slot: Where the object was picked up from (``slot_3``).
        placed: Whether the demo ended with its object in a valid target.
        placed_in: That target, kinesthetic demos' and corrections' name for it.
        placed_target: That target, PvP demos' name for it.
        placed_x: Where a PvP demo's object came to rest (world, m).
        placed_y: (as ``placed_x``).
        placed_z: (as ``placed_x``).
        seed: The collection seed, written by ``collect`` with each demo.
        cycle: The PvP collection cycle that made the demo.
        arrangement: Which arrangement of the scene the demo was recorded in.
        num_candidates: Grasps the PvP planner proposed.
        num_pruned: Of them, those it pruned.
        regrasps: Tactile regrasps made.
        tactile_status: The tactile check's verdict on the grasp.
        taxels_left: Active taxels of the left pad.
        taxels_right: Active taxels of the right pad.
        retrieval_seconds: Length of the PvP retrieval, seconds.
        retrieval_samples: Its recorded samples.
        teach_rate_hz: Rate a taught demo was recorded at.
        start_index: The evaluation start a correction began from.
        takeover_step: A correction's first corrector step (-1: the policy finished alone).
        trigger: The rule that took a correction over ("" without a takeover).
        extra: Every other attribute, by name.
        order: The attributes' names in the order given: HDF5 keeps attributes in creation
            order, so the same attributes given in the same order write the same bytes.
            Empty: the fields' order, then ``extra``'s.

    Raises:
        DatasetError: A name or value is invalid (one line naming the attribute).
    """

    object: str | None = None
    plate: str | None = None
    slot: str | None = None
    placed: bool | None = None
    placed_in: str | None = None
    placed_target: str | None = None
    placed_x: float | None = None
    placed_y: float | None = None
    placed_z: float | None = None
    seed: int | None = None
    cycle: int | None = None
    arrangement: int | None = None
    num_candidates: int | None = None
    num_pruned: int | None = None
    regrasps: int | None = None
    tactile_status: str | None = None
    taxels_left: int | None = None
    taxels_right: int | None = None
    retrieval_seconds: float | None = None
    retrieval_samples: int | None = None
    teach_rate_hz: float | None = None
    start_index: int | None = None
    takeover_step: int | None = None
    trigger: str | None = None
    extra: Mapping[str, AttrValue] = field(default_factory=dict)
    order: tuple[str, ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        for name in NAMED:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _named_value(name, value))
        extra = {key: _extra_value(key, value) for key, value in self.extra.items()}
        object.__setattr__(self, "extra", MappingProxyType(extra))
        present = [name for name in NAMED if getattr(self, name) is not None] + list(extra)
        if not self.order:
            object.__setattr__(self, "order", tuple(present))
        elif sorted(self.order) != sorted(present):
            raise DatasetError(f"episode attribute order {self.order} does not name {present}")

    @classmethod
    def of(cls, attrs: Mapping[str, Any]) -> EpisodeAttrs:
        """The record of attributes given by name, in their order (a record is kept as is)."""
        if isinstance(attrs, EpisodeAttrs):
            return attrs
        for key in attrs:
            _check_name(key)
        named = {key: value for key, value in attrs.items() if key in NAMED}
        extra = {key: value for key, value in attrs.items() if key not in NAMED}
        return cls(**named, extra=extra, order=tuple(attrs))

    @classmethod
    def from_stored(cls, stored: h5py.AttributeManager | Mapping[str, Any]) -> EpisodeAttrs:
        """The record of a demo group's attributes as a file holds them (its bookkeeping,
        ``num_samples`` and ``complete``, left out)."""
        return cls.of(
            {key: _plain(value) for key, value in stored.items() if key not in RESERVED_ATTRS}
        )

    def replaced(self, more: Mapping[str, Any]) -> EpisodeAttrs:
        """These attributes with ``more`` after them; one of the same name replaces its own."""
        return EpisodeAttrs.of({**self, **more})

    @property
    def object_name(self) -> str:
        """The object the demo placed ("" where it does not say)."""
        return self.object or self.plate or ""

    @property
    def was_placed(self) -> bool:
        """``placed``, or in files written before it whether the demo recorded a target."""
        if self.placed is not None:
            return self.placed
        return bool(self.placed_in or self.placed_target)

    @property
    def expert_from(self) -> int:
        """The step the expert's part starts at: a correction's takeover step (-1: the policy
        finished alone); 0 for other demos, the expert's from the first step."""
        return self.takeover_step if self.takeover_step is not None else 0

    def __getitem__(self, key: str) -> AttrValue:
        value = getattr(self, key, None) if key in NAMED else self.extra.get(key)
        if value is None:
            raise KeyError(key)
        return value

    def __iter__(self) -> Iterator[str]:
        return iter(self.order)

    def __len__(self) -> int:
        return len(self.order)

    def __reduce__(self):
        # The read-only view of extra does not pickle; a worker hands its episodes on.
        return EpisodeAttrs.of, (dict(self),)


# Field name -> the kind of scalar it holds (``bool`` only for ``placed``).
NAMED: dict[str, str] = {
    f.name: str(f.type).removesuffix(" | None")
    for f in fields(EpisodeAttrs)
    if f.name not in ("extra", "order")
}


def _check_name(key: Any) -> None:
    if not isinstance(key, str) or not key or "/" in key or key in RESERVED_ATTRS:
        raise DatasetError(
            f"episode attribute name {key!r} is invalid: use a non-empty string without '/', "
            f"not one of {list(RESERVED_ATTRS)}"
        )


def _plain(value: Any) -> Any:
    """A stored value as Python holds it: numpy scalars as numbers, byte strings as text."""
    if isinstance(value, np.generic):
        value = value.item()
    return value.decode() if isinstance(value, bytes) else value


def _named_value(name: str, value: Any) -> AttrValue:
    value = _plain(value)
    kind = NAMED[name]
    if kind == "bool":
        ok = isinstance(value, bool)
    else:
        ok = isinstance(value, _ACCEPTS[kind]) and not isinstance(value, bool)
    if not ok:
        raise DatasetError(
            f"episode attribute {name!r} must be {kind}, got {type(value).__name__} {value!r}"
        )
    return value


def _extra_value(key: str, value: Any) -> AttrValue:
    _check_name(key)
    value = _plain(value) if isinstance(value, np.generic) else value
    if not isinstance(value, (int, float, str, bool)):
        raise DatasetError(
            f"episode attribute {key!r} must be int, float, str or bool, got {type(value).__name__}"
        )
    return value
