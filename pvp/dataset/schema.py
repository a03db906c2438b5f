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

    Attributes:
        source: ``"pvp"``, ``"kinesthetic"`` or ``"correction"`` (a policy's rollouts, some
            taken over and finished by a corrector; see :data:`EXPERT_OBS`).
        teacher: ``"none"`` for PvP; ``"human"`` or ``"simulated"`` for kinesthetic demos;
            ``"human"`` or ``"simulated"`` for corrections.
        task: Task name (non-empty).
        noise_augmented: Whether the place poses were perturbed (see :mod:`pvp.noise`).
        seed: The collection seed.
        config: The full collection config, JSON-serialisable.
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

    def config_json(self) -> str:
        """The config as canonical JSON (sorted keys)."""
        return json.dumps(self.config, sort_keys=True, allow_nan=False)
