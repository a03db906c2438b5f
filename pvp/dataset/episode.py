"""One demonstration's arrays and attributes: what a writer takes and a reader gives back."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from pvp.dataset.attrs import EpisodeAttrs
from pvp.dataset.schema import EXPERT_OBS, OBS_WIDTH, REQUIRED_OBS
from pvp.errors import ArrayError, DatasetError
from pvp.reversal import ACTION_DIM


@dataclass(frozen=True)
class EpisodeData:
    """One demonstration to write: its arrays and attributes, validated on construction.

    :class:`Episode` is what a reader gives back: the same fields, plus the index the file
    gave the demonstration.

    Attributes:
        actions: (T, 7), T >= 1, stored as float64.
        states: (T, S) full simulator state per step, stored as float64.
        obs: At least ``wrist_rgb`` (T, 128, 128, 3) uint8, ``ee_pose`` (T, 7) and
            ``gripper`` (T, 1); extra arrays (T, ...) are stored as given.
        attrs: The demo group's attributes; a mapping of scalars (int, float, str, bool) by
            name is taken as :meth:`EpisodeAttrs.of` reads it.

    Raises:
        DatasetError: A shape, dtype, name or attribute is invalid.
    """

    actions: np.ndarray
    states: np.ndarray
    obs: Mapping[str, np.ndarray]
    attrs: EpisodeAttrs = field(default_factory=EpisodeAttrs)

    def __post_init__(self) -> None:
        actions, states, obs = validated_episode(self.actions, self.states, self.obs)
        object.__setattr__(self, "actions", actions)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "obs", MappingProxyType(obs))
        object.__setattr__(self, "attrs", EpisodeAttrs.of(self.attrs))

    def __reduce__(self):
        # The read-only view of obs does not pickle; a worker hands its episodes to the parent.
        return EpisodeData, (self.actions, self.states, dict(self.obs), self.attrs)

    @property
    def num_samples(self) -> int:
        """Number of steps T."""
        return int(self.actions.shape[0])


@dataclass(frozen=True)
class Episode:
    """One stored demonstration; arrays are read-only.

    Attributes:
        index: Its ``i`` in ``data/demo_<i>``.
        actions: (T, 7) float64.
        states: (T, S) float64.
        obs: Observation arrays by name, each (T, ...).
        attrs: The episode attributes given at write time, as the file holds them.
    """

    index: int
    actions: np.ndarray
    states: np.ndarray
    obs: Mapping[str, np.ndarray]
    attrs: EpisodeAttrs

    @property
    def num_samples(self) -> int:
        """Number of steps T."""
        return int(self.actions.shape[0])


def stack_frames(frames: np.ndarray, t: int, n: int = 4) -> np.ndarray:
    """The last ``n`` frames up to step ``t``, oldest first, concatenated on channels.

    Steps before the start repeat the first frame, as the policy sees at the episode start.

    Args:
        frames: Frames (T, H, W, C).
        t: Current step, 0 <= t < T.
        n: Number of frames (>= 1).

    Returns:
        (H, W, C * n), same dtype as ``frames``.
    """
    frames = np.asarray(frames)
    if frames.ndim != 4:
        raise ArrayError(f"frames must have shape (T, H, W, C), got {frames.shape}")
    if not 0 <= t < frames.shape[0]:
        raise ArrayError(f"t must be in [0, {frames.shape[0] - 1}], got {t}")
    if n < 1:
        raise ArrayError(f"n must be >= 1, got {n}")
    idx = [max(0, t - n + 1 + j) for j in range(n)]
    return np.concatenate([frames[i] for i in idx], axis=-1)


def validated_episode(
    actions: np.ndarray, states: np.ndarray, obs: Mapping[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    actions = np.asarray(actions)
    states = np.asarray(states)
    if actions.ndim != 2 or actions.shape[1] != ACTION_DIM or actions.shape[0] < 1:
        raise DatasetError(f"actions must have shape (T, 7) with T >= 1, got {actions.shape}")
    t = actions.shape[0]
    if states.ndim != 2 or states.shape[0] != t:
        raise DatasetError(f"states must have shape ({t}, S) like actions, got {states.shape}")
    for name, arr in (("actions", actions), ("states", states)):
        if not np.issubdtype(arr.dtype, np.number) or not np.all(np.isfinite(arr)):
            raise DatasetError(f"{name} must be finite numbers")
    missing = [k for k in REQUIRED_OBS if k not in obs]
    if missing:
        raise DatasetError(f"obs is missing {missing}; required: {list(REQUIRED_OBS)}")
    out: dict[str, np.ndarray] = {}
    for name, value in obs.items():
        arr = np.asarray(value)
        if not isinstance(name, str) or not name or "/" in name:
            raise DatasetError(f"obs name {name!r} is invalid: use a non-empty string without '/'")
        if arr.ndim < 1 or arr.shape[0] != t:
            raise DatasetError(f"obs/{name} must have {t} steps like actions, got {arr.shape}")
        want = OBS_WIDTH.get(name)
        if want is not None and arr.shape[1:] != want:
            raise DatasetError(f"obs/{name} must have shape ({t}, {', '.join(map(str, want))})")
        if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_):
            raise DatasetError(f"obs/{name} must be numeric, got dtype {arr.dtype}")
        if name == EXPERT_OBS and (arr.shape[1:] != (1,) or arr.dtype != np.bool_):
            raise DatasetError(f"obs/{EXPERT_OBS} must be bool of shape ({t}, 1)")
        if name == "wrist_rgb":
            if arr.dtype != np.uint8:
                raise DatasetError(f"obs/wrist_rgb must be uint8, got {arr.dtype}")
        elif name in OBS_WIDTH:
            arr = arr.astype(np.float64)
        out[name] = arr
    return actions.astype(np.float64), states.astype(np.float64), out
