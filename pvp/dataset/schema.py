"""What a dataset file is: its format tag, its required observations, and its metadata."""

from __future__ import annotations

import json
import logging
import sys
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Literal, Union

from pvp.errors import DatasetError

log = logging.getLogger(__name__)

FORMAT = "pvp-workbench/1"
IMAGE_SHAPE = (128, 128, 3)
REQUIRED_OBS = ("wrist_rgb", "ee_pose", "gripper")
OBS_WIDTH = {"ee_pose": (7,), "gripper": (1,), "wrist_rgb": IMAGE_SHAPE}
RESERVED_ATTRS = ("num_samples", "complete")
_VERSIONED_PACKAGES = ("numpy", "mujoco", "h5py")

Source = Literal["pvp", "kinesthetic", "correction"]
AttrValue = Union[int, float, str, bool]  # noqa: UP007 (a runtime alias; py3.10 target)
TEACHERS: dict[str, tuple[str, ...]] = {
    "pvp": ("none",),
    "kinesthetic": ("human", "simulated"),
    "correction": ("human", "simulated"),  # who took over the policy's rollouts
}
EXPERT_OBS = "expert"  # a correction's per-step marks: True where the corrector acted
TAKEOVER_ATTR = "takeover_step"  # a correction's first corrector step; -1: never taken over


def package_versions() -> dict[str, str]:
    """Versions of the packages that shape the data, plus Python's; missing ones are skipped."""
    out = {"python": sys.version.split()[0]}
    for name in _VERSIONED_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            log.debug("package %s not installed; version not recorded", name)
    return out


@dataclass(frozen=True)
class DatasetMeta:
    """What a dataset was collected with; fixed for the life of the file.

    One schema for every source: the fields below are the file's ``data`` attributes, and
    ``config`` is the run's settings, whose keys depend on the source (a PvP run stores its
    whole :class:`~pvp.collection.config.CollectionConfig`; a teaching or correction run its
    task, seed, scene, rate and how its starts were drawn). What readers take from the config
    is read here alone, checked where the file is read: :attr:`scene`, :attr:`rate_hz` and
    :attr:`query`.

    Attributes:
        source: ``"pvp"``, ``"kinesthetic"`` or ``"correction"`` (a policy's rollouts, some
            taken over and finished by a corrector; see :data:`EXPERT_OBS`).
        teacher: ``"none"`` for PvP; ``"human"`` or ``"simulated"`` for kinesthetic demos;
            ``"human"`` or ``"simulated"`` for corrections.
        task: Task name (non-empty).
        noise_augmented: Whether the place poses were perturbed (see :mod:`pvp.noise`).
        seed: The collection seed.
        config: The full collection config, JSON-serialisable. Where present, ``scene`` is
            an object, ``rate_hz`` (teaching, corrections) and ``reversal.dt`` (PvP) are
            positive numbers, and ``query`` is text.

    Raises:
        DatasetError: A field, or one of the config's keys above, holds what it may not.
    """

    source: Source
    teacher: str
    task: str
    noise_augmented: bool
    seed: int
    config: dict[str, Any]

    def __post_init__(self) -> None:
        if self.source not in TEACHERS:
            raise DatasetError(f"source must be one of {list(TEACHERS)}, got {self.source!r}")
        if self.teacher not in TEACHERS[self.source]:
            raise DatasetError(
                f"teacher for source={self.source!r} must be one of "
                f"{list(TEACHERS[self.source])}, got {self.teacher!r}"
            )
        if not isinstance(self.task, str) or not self.task:
            raise DatasetError(f"task must be a non-empty string, got {self.task!r}")
        if not isinstance(self.noise_augmented, bool):
            raise DatasetError(
                f"noise_augmented must be True or False, got {self.noise_augmented!r}"
            )
        if (
            not isinstance(self.seed, int)
            or isinstance(self.seed, bool)
            or self.seed.bit_length() > 63
        ):
            raise DatasetError(f"seed must be an integer (64-bit), got {self.seed!r}")
        if not isinstance(self.config, dict):
            raise DatasetError(f"config must be a dict, got {type(self.config).__name__}")
        try:
            json.dumps(self.config, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise DatasetError(f"config must be JSON-serialisable: {exc}") from None
        _check_config_keys(self.config)

    def config_json(self) -> str:
        """The config as canonical JSON (sorted keys)."""
        return json.dumps(self.config, sort_keys=True, allow_nan=False)

    @property
    def scene(self) -> dict[str, Any] | None:
        """The scene the demos were recorded in, as stored (None if the file does not say)."""
        scene = self.config.get("scene")
        return dict(scene) if scene is not None else None

    @property
    def rate_hz(self) -> float | None:
        """Actions per second of the demos (None if the file does not say): a teaching or
        correction run's ``rate_hz``, else one over a PvP run's ``reversal.dt``."""
        if "rate_hz" in self.config:
            return float(self.config["rate_hz"])
        dt = (self.config.get("reversal") or {}).get("dt")
        return 1.0 / float(dt) if dt else None

    @property
    def query(self) -> str | None:
        """The text naming the objects a PvP run collected (None if empty or not said)."""
        query = self.config.get("query")
        return query if isinstance(query, str) and query.strip() else None


def _check_config_keys(config: dict[str, Any]) -> None:
    """Refuse a config whose keys that readers use hold the wrong kind of value."""
    reversal = config.get("reversal")
    checks = (
        ("scene", config.get("scene"), lambda v: isinstance(v, dict), "an object"),
        ("rate_hz", config.get("rate_hz"), _positive, "a positive number"),
        ("reversal", reversal, lambda v: isinstance(v, dict), "an object"),
        ("query", config.get("query"), lambda v: isinstance(v, str), "text"),
    )
    if isinstance(reversal, dict):
        checks += (("reversal.dt", reversal.get("dt"), _positive, "a positive number"),)
    for key, value, ok, kind in checks:
        if value is not None and not ok(value):
            raise DatasetError(f"config's {key} must be {kind}, got {value!r}")


def _positive(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0
