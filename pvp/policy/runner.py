"""A trained policy behind the interface evaluation rolls out: newest wrist frame in, action out.

The runner keeps the frame history itself (the first frame repeated until four have been
seen, as the loader stacks them), resizes frames as the loader did, and turns the network's
low-noise action back into workbench units. Its draws come from a generator re-seeded at each
:meth:`LearnedPolicy.reset`, so a rollout's actions depend only on its seed.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from pvp.errors import ConfigError
from pvp.policy.checkpoint import CheckpointMeta, load_network, read_meta
from pvp.policy.data import ActionStats, prepare_frame
from pvp.policy.heads import MODE_CHOICES, ModeChoice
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
    """

    def __init__(self, net: PolicyNetwork, stats: ActionStats, mode: ModeChoice = "sample"):
        if mode not in MODE_CHOICES:
            raise ConfigError(f"unknown --mode {mode!r}: valid are {', '.join(MODE_CHOICES)}")
        self.net, self.stats, self.mode = net.eval(), stats, mode
        cfg = net.config
        self.size, self.frames = cfg.image_size, cfg.frames
        self._history: deque[np.ndarray] = deque(maxlen=cfg.frames)
        self._generator = torch.Generator().manual_seed(0)

    @staticmethod
    def load(
        folder: str | Path, mode: ModeChoice = "sample"
    ) -> tuple[LearnedPolicy, CheckpointMeta]:
        """The policy of a run folder and its ``policy.json``."""
        meta = read_meta(Path(folder))
        return LearnedPolicy(load_network(Path(folder), meta), meta.stats, mode), meta

    def reset(self, seed: int) -> None:
        self._history.clear()
        self._generator.manual_seed(int(seed))

    def act(self, frame: np.ndarray) -> np.ndarray:
        small = prepare_frame(np.asarray(frame, dtype=np.uint8), self.size)
        if not self._history:
            self._history.extend([small] * self.frames)
        else:
            self._history.append(small)
        x = frames_to_tensor(np.stack(self._history)[None])
        with torch.no_grad():
            action = self.net(x).low_noise_action(self.mode, self._generator)[0]
        return self.stats.denormalize(action.double().numpy())
