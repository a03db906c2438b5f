"""The training data of a policy: chosen demos of dataset files, held in memory.

Demos are chosen as nested subsets, so a policy trained on 8 demos saw a subset of what one
trained on 32 saw: the file's ``mask/<N>_demos`` when it has one, else the first N placed
demos in file order. Unplaced demos (a teaching session saved with the plate still in the
air) are left out unless asked for. Validation uses the placed demos that follow the training
ones.

A correction (``source="correction"``) is a policy's rollout that a corrector may have taken
over: its ``obs/expert`` (T, 1) marks the steps the corrector acted. Trained on its expert
segment (HG-DAgger), only those steps are samples and only their actions are chunk targets;
the policy's frames before them still feed the frame stack. A demo without ``obs/expert`` is
the expert's at every step.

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

from pvp.dataset import EXPERT_OBS, DatasetReader, Episode
from pvp.errors import ConfigError, DatasetError
from pvp.policy.config import SEGMENTS, Segment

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

    def unscaled(self, dims: Sequence[int]) -> ActionStats:
        """These statistics with ``dims`` left in their own units (mean 0, deviation 1)."""
        mean, std = self.mean.copy(), self.std.copy()
        mean[list(dims)], std[list(dims)] = 0.0, 1.0
        return ActionStats(mean, std)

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
    reader: DatasetReader,
    n: int,
    val_demos: int,
    include_unplaced: bool = False,
    expert_only: bool = False,
) -> DemoSelection:
    """Choose N training demos and up to ``val_demos`` validation demos (nested subsets).

    With ``expert_only`` a correction the policy finished alone (no expert step) is not a
    demo: N counts episodes with a corrector's part.

    Raises:
        ConfigError: ``n`` is not a positive integer.
        DatasetError: The file holds fewer than ``n`` usable demos.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"--demos must be a positive integer, got {n!r}")
    usable = reader.indices if include_unplaced else reader.placed_indices()
    alone = {i for i, s in zip(reader.indices, reader.takeover_steps, strict=True) if s < 0}
    if expert_only and alone:
        usable = tuple(i for i in usable if i not in alone)
    skipped = reader.num_episodes - len(usable)
    if n > len(usable):
        why = (
            "unplaced demos or rollouts nobody took over"
            if expert_only and alone
            else "unplaced demos"
        )
        extra = f" ({skipped} {why} left out)" if skipped else ""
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
        chunk_mask: (F, K) float32, 1 for the chunk's targets and 0 for the padding (and,
            training on the expert segment, for the policy's own actions).
        size: S, the network's input size.
        pad: Random-shift padding p.
        digest: sha256 of the demos' indices, actions, stored frames and expert marks.
        lengths: Steps of each demo.
        rows: (R,) the steps that are samples (all F, or the expert steps); batches draw from
            these.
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
        rows: np.ndarray | None = None,
    ) -> None:
        self.frames, self.actions, self.stack = frames, actions, stack
        self.chunk, self.chunk_mask = chunk, chunk_mask
        self.size, self.pad, self.digest, self.lengths = size, pad, digest, lengths
        self.rows = np.arange(len(actions)) if rows is None else np.asarray(rows, np.int64)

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


@dataclass(frozen=True)
class RawDemo:
    """One stored demo as read: frames (T, H, W, 3) uint8, actions (T, D) float64 and
    expert marks (T,) bool (all True for a demo without ``obs/expert``)."""

    frames: np.ndarray
    actions: np.ndarray
    expert: np.ndarray


def expert_marks(episode: Episode) -> np.ndarray:
    """(T,) bool: where the expert acted (every step of a demo without ``obs/expert``).

    Raises:
        DatasetError: ``obs/expert`` is not one bool per step.
    """
    t = episode.num_samples
    marks = episode.obs.get(EXPERT_OBS)
    if marks is None:
        return np.ones(t, dtype=bool)
    marks = np.asarray(marks)
    if marks.dtype != np.bool_ or marks.size != t:
        raise DatasetError(f"demo_{episode.index}: obs/{EXPERT_OBS} must be {t} bools (T, 1)")
    return marks.reshape(t)


def read_demos(reader: DatasetReader, indices: Sequence[int], digest) -> list[RawDemo]:
    """Stored frames, actions and expert marks of each demo; ``digest`` (a hashlib object)
    takes in exactly that content (the marks only where the file stores them)."""
    out = []
    for i in indices:
        ep = reader.episode(i)
        rgb = np.asarray(ep.obs["wrist_rgb"])
        act = np.asarray(ep.actions, dtype=np.float64)
        digest.update(json.dumps([i, list(rgb.shape), list(act.shape)]).encode())
        digest.update(np.ascontiguousarray(act).tobytes())
        digest.update(np.ascontiguousarray(rgb).tobytes())
        expert = expert_marks(ep)
        if EXPERT_OBS in ep.obs:
            digest.update(expert.tobytes())
        out.append(RawDemo(rgb, act, expert))
    return out


def build_demo_set(
    demos: Sequence[RawDemo],
    size: int,
    frames_per_sample: int,
    pad: int,
    stats: ActionStats | None = None,
    chunk: int = 1,
    segment: Segment = "all",
    digest: str = "",
    unscaled: Sequence[int] = (),
) -> tuple[DemoSet, ActionStats]:
    """Demos in memory; normalised with ``stats`` (default: the statistics of the actions
    that train, the expert's alone on the expert segment, ``unscaled`` dimensions left in
    their own units).

    Raises:
        DatasetError: No demos given, or no step of them is the expert's.
    """
    if not demos:
        raise DatasetError("no demos to load")
    if segment not in SEGMENTS:
        raise ConfigError(f"unknown --segment {segment!r}: valid are {', '.join(SEGMENTS)}")
    all_actions = np.concatenate([d.actions for d in demos], axis=0)
    trained = np.concatenate([d.expert for d in demos]) if segment == "expert" else None
    if trained is not None and not trained.any():
        raise DatasetError("the demos hold no expert step to train on; try --segment all")
    used = all_actions if trained is None else all_actions[trained]
    stats = stats or ActionStats.of(used).unscaled(unscaled)
    frames = np.stack([prepare_frame(f, size) for d in demos for f in d.frames])
    if pad:
        frames = np.pad(frames, ((0, 0), (pad, pad), (pad, pad), (0, 0)), mode="edge")
    lengths = tuple(len(d.actions) for d in demos)
    normalised = stats.normalize(all_actions).astype(np.float32)
    stack = _stack_index(lengths, frames_per_sample)
    rows, mask = chunk_index(lengths, chunk)
    sample_rows = None
    if trained is not None:
        mask = mask * trained[rows].astype(np.float32)  # the policy's actions are no target
        sample_rows = np.flatnonzero(trained)
    demo_set = DemoSet(
        frames, normalised, stack, rows, mask, size, pad, digest, lengths, sample_rows
    )
    return demo_set, stats


def load_demo_set(
    reader: DatasetReader,
    indices: Sequence[int],
    size: int,
    frames_per_sample: int,
    pad: int,
    stats: ActionStats | None = None,
    chunk: int = 1,
    segment: Segment = "all",
) -> tuple[DemoSet, ActionStats]:
    """Load demos of one file into memory (see :func:`build_demo_set`).

    Raises:
        DatasetError: No demos given, or a demo is damaged.
    """
    if not indices:
        raise DatasetError(f"{reader.path}: no demos to load")
    digest = hashlib.sha256()
    demos = read_demos(reader, indices, digest)
    return build_demo_set(
        demos, size, frames_per_sample, pad, stats, chunk, segment, digest.hexdigest()
    )
