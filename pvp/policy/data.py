"""The training data of a policy: chosen demos of one dataset file, held in memory.

Demos are chosen as nested subsets, so a policy trained on 8 demos saw a subset of what one
trained on 32 saw: the file's ``mask/<N>_demos`` when it has one, else the first N placed
demos in file order. Unplaced demos (a teaching session saved with the plate still in the
air) are left out unless asked for. Validation uses the placed demos that follow the training
ones.

Frames stay uint8, resized once to the network's input size and padded for the random-shift
augmentation; a batch stacks the last ``frames`` frames of each sample (the first frame
repeated at an episode's start, as :func:`pvp.dataset.stack_frames` does) and crops all of
them at one random offset. A sample's target is the chunk of the next K actions (its own
and the K - 1 after it); past an episode's end the chunk is padded with the episode's final
action and masked out of the loss.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from pvp.dataset import DatasetReader
from pvp.errors import ConfigError, DatasetError

STD_FLOOR = 1e-6  # an action dimension that never varies is left unscaled, not divided by 0


def prepare_frame(frame: np.ndarray, size: int) -> np.ndarray:
    """A stored or live wrist frame (H, W, 3) uint8 at the network's input size."""
    if frame.shape[0] == size and frame.shape[1] == size:
        return np.ascontiguousarray(frame)
    return cv2.resize(frame, (size, size), interpolation=cv2.INTER_AREA)


@dataclass(frozen=True)
class ActionStats:
    """Per-dimension mean and standard deviation of the training actions.

    Attributes:
        mean: (D,) float64.
        std: (D,) float64, floored at :data:`STD_FLOOR`.
    """

    mean: np.ndarray
    std: np.ndarray

    @staticmethod
    def of(actions: np.ndarray) -> ActionStats:
        """Statistics of actions (T, D)."""
        actions = np.asarray(actions, dtype=np.float64)
        return ActionStats(actions.mean(axis=0), np.maximum(actions.std(axis=0), STD_FLOOR))

    def normalize(self, actions: np.ndarray) -> np.ndarray:
        """(…, D) actions -> zero mean, unit deviation."""
        return (np.asarray(actions, dtype=np.float64) - self.mean) / self.std

    def denormalize(self, actions: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`normalize`."""
        return np.asarray(actions, dtype=np.float64) * self.std + self.mean

    def to_json(self) -> dict[str, list[float]]:
        """Plain lists (float64 round-trips exactly through JSON's repr)."""
        return {"mean": self.mean.tolist(), "std": self.std.tolist()}

    @staticmethod
    def from_json(data: dict[str, list[float]]) -> ActionStats:
        """Inverse of :meth:`to_json`.

        Raises:
            ValueError: Lengths that differ, or values that are not finite (a deviation also
                not positive): actions made from them would be NaN or infinite.
        """
        mean, std = np.asarray(data["mean"], float), np.asarray(data["std"], float)
        if mean.shape != std.shape or mean.ndim != 1:
            raise ValueError(f"action stats of shapes {mean.shape} and {std.shape}")
        if not (np.isfinite(mean).all() and np.isfinite(std).all() and (std > 0).all()):
            raise ValueError("action stats that are not finite, or a deviation not above 0")
        return ActionStats(mean, std)


@dataclass(frozen=True)
class DemoSelection:
    """Which demos of a file train and which validate.

    Attributes:
        train: Demo indices used for training (N of them).
        val: Demo indices held out for the validation loss (may be empty).
        source: How ``train`` was chosen: ``"mask/<N>_demos"`` or ``"first N placed"``.
    """

    train: tuple[int, ...]
    val: tuple[int, ...]
    source: str


def _mask_indices(reader: DatasetReader, n: int) -> tuple[int, ...] | None:
    names = reader.masks.get(f"{n}_demos")
    if names is None:
        return None
    return tuple(int(name.partition("_")[2]) for name in names)


def select_demos(
    reader: DatasetReader, n: int, val_demos: int, include_unplaced: bool = False
) -> DemoSelection:
    """Choose N training demos and up to ``val_demos`` validation demos (nested subsets).

    Raises:
        ConfigError: ``n`` is not a positive integer.
        DatasetError: The file holds fewer than ``n`` usable demos.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"--demos must be a positive integer, got {n!r}")
    usable = reader.indices if include_unplaced else reader.placed_indices()
    skipped = reader.num_episodes - len(usable)
    if n > len(usable):
        extra = f" ({skipped} unplaced demos left out)" if skipped else ""
        raise DatasetError(
            f"--demos {n} is more than {reader.path} holds: {len(usable)} usable demos{extra}"
        )
    # mask/<N>_demos names the first N placed demos (pvp.filter_keys): not a subset with unplaced
    masked = None if include_unplaced else _mask_indices(reader, n)
    if masked is not None:
        allowed = set(usable)
        train = tuple(i for i in masked if i in allowed)
        source = f"mask/{n}_demos"
    else:
        train, source = usable[:n], f"first {n} placed" if not include_unplaced else f"first {n}"
    rest = [i for i in usable if i not in set(train)]
    return DemoSelection(train, tuple(rest[:val_demos]), source)


class DemoSet:
    """Frames and normalised actions of some demos, ready to batch.

    Args:
        frames: (F, S + 2p, S + 2p, 3) uint8, every step of every demo, padded by ``pad``.
        actions: (F, D) float32 normalised actions.
        stack: (F, n) indices into ``frames`` of each step's stacked frames, oldest first.
        chunk: (F, K) indices into ``actions`` of each step's target chunk, the last index
            of its episode repeated past the end.
        chunk_mask: (F, K) float32, 1 for the chunk's real actions and 0 for the padding.
        size: S, the network's input size.
        pad: Random-shift padding p.
        digest: sha256 of the demos' indices, actions and stored frames.
        lengths: Steps of each demo.
    """

    def __init__(
        self,
        frames: np.ndarray,
        actions: np.ndarray,
        stack: np.ndarray,
        chunk: np.ndarray,
        chunk_mask: np.ndarray,
        size: int,
        pad: int,
        digest: str,
        lengths: tuple[int, ...],
    ) -> None:
        self.frames, self.actions, self.stack = frames, actions, stack
        self.chunk, self.chunk_mask = chunk, chunk_mask
        self.size, self.pad, self.digest, self.lengths = size, pad, digest, lengths

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    def _crop(self, rows: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        s = self.size
        out = np.empty((len(rows), self.stack.shape[1], s, s, 3), dtype=np.uint8)
        for b, (row, (dy, dx)) in enumerate(zip(rows, offsets, strict=True)):
            out[b] = self.frames[self.stack[row], dy : dy + s, dx : dx + s]
        return out

    def batch(self, rows: np.ndarray, rng: np.random.Generator | None) -> tuple:
        """Frames (B, n, S, S, 3) uint8, target chunks (B, K, D) and their masks (B, K) of
        the given sample rows.

        With ``rng`` each sample is shifted by a random offset in [-p, p] (the same for its
        stacked frames); without, it is cropped at the centre (what a rollout sees).
        """
        rows = np.asarray(rows)
        if rng is None or self.pad == 0:
            offsets = np.full((len(rows), 2), self.pad)
        else:
            offsets = rng.integers(0, 2 * self.pad + 1, size=(len(rows), 2))
        chunks = self.actions[self.chunk[rows]]
        return self._crop(rows, offsets), chunks, self.chunk_mask[rows]


def _stack_index(lengths: Sequence[int], n: int) -> np.ndarray:
    rows = []
    start = 0
    for length in lengths:
        for t in range(length):
            rows.append([start + max(0, t - n + 1 + j) for j in range(n)])
        start += length
    return np.asarray(rows, dtype=np.int64).reshape(-1, n)


def chunk_index(lengths: Sequence[int], k: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows (F, K) of each step's next K actions within its episode, and their mask (F, K):
    past an episode's end the row repeats the episode's last action, masked 0."""
    rows, mask = [], []
    start = 0
    for length in lengths:
        t = np.arange(length)[:, None] + np.arange(k)[None, :]
        rows.append(start + np.minimum(t, length - 1))
        mask.append((t < length).astype(np.float32))
        start += length
    return np.concatenate(rows).astype(np.int64), np.concatenate(mask)


def _read_demos(reader: DatasetReader, indices: Sequence[int]) -> tuple[list, list, str]:
    """Stored frames and actions of each demo, and a digest of exactly that content."""
    digest = hashlib.sha256()
    frames, actions = [], []
    for i in indices:
        ep = reader.episode(i)
        rgb = np.asarray(ep.obs["wrist_rgb"])
        act = np.asarray(ep.actions, dtype=np.float64)
        digest.update(json.dumps([i, list(rgb.shape), list(act.shape)]).encode())
        digest.update(np.ascontiguousarray(act).tobytes())
        digest.update(np.ascontiguousarray(rgb).tobytes())
        frames.append(rgb)
        actions.append(act)
    return frames, actions, digest.hexdigest()


def load_demo_set(
    reader: DatasetReader,
    indices: Sequence[int],
    size: int,
    frames_per_sample: int,
    pad: int,
    stats: ActionStats | None = None,
    chunk: int = 1,
) -> tuple[DemoSet, ActionStats]:
    """Load demos into memory; normalise with ``stats`` (default: their own statistics).

    Raises:
        DatasetError: No demos given, or a demo is damaged.
    """
    if not indices:
        raise DatasetError(f"{reader.path}: no demos to load")
    raw_frames, raw_actions, digest = _read_demos(reader, indices)
    all_actions = np.concatenate(raw_actions, axis=0)
    stats = stats or ActionStats.of(all_actions)
    resized = [prepare_frame(f, size) for demo in raw_frames for f in demo]
    frames = np.stack(resized)
    if pad:
        frames = np.pad(frames, ((0, 0), (pad, pad), (pad, pad), (0, 0)), mode="edge")
    lengths = tuple(len(a) for a in raw_actions)
    normalised = stats.normalize(all_actions).astype(np.float32)
    stack = _stack_index(lengths, frames_per_sample)
    rows, mask = chunk_index(lengths, chunk)
    return DemoSet(frames, normalised, stack, rows, mask, size, pad, digest, lengths), stats
