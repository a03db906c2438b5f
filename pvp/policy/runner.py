"""A trained policy behind the interface evaluation rolls out: newest wrist frame in, action out.

The runner keeps the frame history itself (the first frame repeated until four have been
seen, as the loader stacks them), resizes frames as the loader did, and turns the network's
low-noise actions back into workbench units. A policy that predicts chunks of K actions is
executed as its :class:`~pvp.policy.config.ChunkExecution` says: by temporal ensembling (a
prediction at every step, the step's action the weighted mean of the K predictions that
cover it, the gripper command included, so no single prediction can open the hand), or by a
receding horizon (the first k actions of a chunk, then a new prediction). A mixture's new
prediction takes its component as ``ChunkExecution.component`` says: drawn anew, the one
nearest the plan already committed, or the first prediction's. Its draws come from a
generator re-seeded at each :meth:`LearnedPolicy.reset`, so a rollout's actions depend only
on its seed.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from pvp.errors import ConfigError
from pvp.policy.checkpoint import CheckpointMeta, load_network, read_meta
from pvp.policy.config import ChunkExecution
from pvp.policy.data import ActionStats, prepare_frame
from pvp.policy.heads import MODE_CHOICES, Mixture, ModeChoice
from pvp.policy.network import PolicyNetwork, frames_to_tensor


class PlacePolicy(Protocol):
    """What a placing rollout needs of a policy."""

    def reset(self, seed: int) -> None:
        """Forget the frame history and re-seed the policy's draws."""

    def act(self, frame: np.ndarray) -> np.ndarray:
        """The action (7,) for the newest wrist frame (H, W, 3) uint8."""


class LearnedPolicy:
    """A :class:`PolicyNetwork` with its action statistics, acting at low noise.

    Args:
        net: The trained network (eval mode).
        stats: The training actions' statistics.
        mode: ``"sample"`` draws the mixture component from its weights (robomimic's
            low-noise evaluation); ``"likeliest"`` takes the heaviest component.
        chunking: How chunks of more than one action are executed.
    """

    def __init__(
        self,
        net: PolicyNetwork,
        stats: ActionStats,
        mode: ModeChoice = "sample",
        chunking: ChunkExecution | None = None,
    ):
        if mode not in MODE_CHOICES:
            raise ConfigError(f"unknown --mode {mode!r}: valid are {', '.join(MODE_CHOICES)}")
        self.net, self.stats, self.mode = net.eval(), stats, mode
        self.chunking = chunking or ChunkExecution()
        cfg = net.config
        self.size, self.frames = cfg.image_size, cfg.frames
        self._history: deque[np.ndarray] = deque(maxlen=cfg.frames)
        self._chunks = _ChunkQueue(cfg.chunk, self.chunking)
        self._generator = torch.Generator().manual_seed(0)
        self.components: list[int] = []  # the component of each prediction this rollout

    @staticmethod
    def load(
        folder: str | Path, mode: ModeChoice = "sample", chunking: ChunkExecution | None = None
    ) -> tuple[LearnedPolicy, CheckpointMeta]:
        """The policy of a run folder and its ``policy.json``."""
        meta = read_meta(Path(folder))
        net = load_network(Path(folder), meta)
        return LearnedPolicy(net, meta.stats, mode, chunking), meta

    def reset(self, seed: int) -> None:
        self._history.clear()
        self._chunks.clear()
        self.components.clear()
        self._generator.manual_seed(int(seed))

    def act(self, frame: np.ndarray) -> np.ndarray:
        small = prepare_frame(np.asarray(frame, dtype=np.uint8), self.size)
        if not self._history:
            self._history.extend([small] * self.frames)
        else:
            self._history.append(small)
        if self._chunks.wants_prediction():
            x = frames_to_tensor(np.stack(self._history)[None])
            with torch.no_grad():
                chunk = self._predict(x)
            self._chunks.add(self.stats.denormalize(chunk.double().numpy()))
        return self._chunks.next_action()

    def _predict(self, x: torch.Tensor) -> torch.Tensor:
        """The normalised chunk (K, D) for stacked frames ``x`` (1, C, H, W)."""
        cfg = self.net.config
        if cfg.head == "flow" or cfg.modes == 1:
            return self.net.act(x, self.mode, self._generator)[0]
        features = self.net.features(x)
        mixture = self.net.mixture(features)
        if self.chunking.component == "mean":
            return self.net.chunk(mixture.mean(), features)[0]
        k = self._component(mixture)
        self.components.append(k)
        flat = mixture.component_action(torch.tensor([k]), self._generator)
        return self.net.chunk(flat, features)[0]

    def _component(self, mixture: Mixture) -> int:
        """The component this prediction takes (``ChunkExecution.component``)."""
        how = self.chunking.component  # "drawn" draws as net.act does, with the same draws
        if how == "first" and self.components:
            return self.components[0]
        committed = self._chunks.committed_plan() if how == "nearest" else None
        if committed is None:
            return int(mixture.choose(self.mode, self._generator)[0])
        cfg = self.net.config
        plans = mixture.means[0].double().numpy().reshape(cfg.modes, cfg.chunk, cfg.motion_dim)
        committed_motion = self.stats.normalize(committed)[:, : cfg.motion_dim]
        gap = plans[:, : len(committed)] - committed_motion[None]
        return int(np.argmin((gap * gap).sum(axis=(1, 2))))


class _ChunkQueue:
    """The chunks predicted so far and the action each step takes from them.

    Args:
        k: Actions per chunk.
        how: Temporal ensembling or a receding horizon.
    """

    def __init__(self, k: int, how: ChunkExecution) -> None:
        self.k, self.how = k, how
        self.execute = how.execute if 0 < how.execute <= k else k
        self._chunks: deque[np.ndarray] = deque(maxlen=k)  # newest last, each (K, D)
        self._used = 0  # actions taken from the newest chunk (receding horizon)

    def clear(self) -> None:
        self._chunks.clear()
        self._used = 0

    def wants_prediction(self) -> bool:
        """Whether this step needs a new chunk (every step when ensembling)."""
        if self.how.kind == "ensemble" or not self._chunks:
            return True
        return self._used >= self.execute

    def add(self, chunk: np.ndarray) -> None:
        self._chunks.append(chunk)
        self._used = 0

    def committed_plan(self) -> np.ndarray | None:
        """The actions (n, D) the chunks so far already give the coming steps, before this
        step's prediction is added: their ensemble (temporal ensembling) or the unexecuted
        rest of the newest chunk (receding horizon); None when nothing is committed."""
        if not self._chunks:
            return None
        if self.how.kind == "receding":
            rest = self._chunks[-1][self._used :]
            return rest if len(rest) else None
        # After this step's chunk is added, the one predicted `age` steps ago holds the
        # coming step r at row age + r; a chunk made K - 1 steps ago covers only this step.
        ages = np.arange(len(self._chunks), 0, -1)  # oldest first, as the deque is
        rows = []
        for r in range(self.k - 1):
            covering = [(c, a) for c, a in zip(self._chunks, ages, strict=True) if a + r < self.k]
            if not covering:
                break
            weights = np.exp(self.how.decay * np.array([a for _, a in covering], dtype=float))
            stacked = np.stack([c[a + r] for c, a in covering])
            rows.append((weights[:, None] * stacked).sum(axis=0) / weights.sum())
        return np.stack(rows) if rows else None

    def next_action(self) -> np.ndarray:
        """The action of this step (D,), in workbench units."""
        if self.how.kind == "receding":
            action = self._chunks[-1][self._used]
            self._used += 1
            return action
        # The chunk predicted `age` steps ago holds this step's action at row `age`.
        ages = np.arange(len(self._chunks))[::-1]
        rows = np.stack([c[a] for c, a in zip(self._chunks, ages, strict=True)])
        weights = np.exp(self.how.decay * ages)
        return (weights[:, None] * rows).sum(axis=0) / weights.sum()
