"""The policy network: stacked wrist frames -> encoder -> MLP -> a head over action chunks.

The head is a Gaussian mixture (one component for the Gaussian, five for the paper's
mixture) or a flow-matching denoiser; either covers the next K actions (K = ``chunk``), seen
as one flat vector of K * 7 normalised values. With a binary gripper channel the head covers
the K * 6 motion values and a logistic output gives each step's probability that the gripper
stays closed; that probability is the chunk's gripper entry (its statistics are the identity,
so the entry is the command itself).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from pvp.policy.config import ModeChoice, NetworkConfig
from pvp.policy.encoders import build_encoder
from pvp.policy.flow import FlowHead
from pvp.policy.heads import Mixture, MixtureHead
from pvp.reversal import GRIPPER_CLOSED, GRIPPER_OPEN


def frames_to_tensor(frames: np.ndarray) -> torch.Tensor:
    """uint8 frames (B, N, H, W, 3), oldest first -> float (B, 3N, H, W) in [-1, 1]."""
    x = torch.from_numpy(np.ascontiguousarray(frames))
    b, n, h, w, c = x.shape
    x = x.permute(0, 1, 4, 2, 3).reshape(b, n * c, h, w)
    return x.to(torch.float32).div_(127.5).sub_(1.0)


class PolicyNetwork(nn.Module):
    """pi(a_t..a_{t+K-1} | o_t): four stacked frames in, a distribution over a chunk of K
    normalised actions out."""

    def __init__(self, cfg: NetworkConfig) -> None:
        super().__init__()
        self.config = cfg
        self.encoder = build_encoder(cfg)
        layers: list[nn.Module] = []
        width = self.encoder.out_dim
        for hidden in cfg.mlp:
            layers += [nn.Linear(width, hidden), nn.ReLU(inplace=True)]
            width = hidden
        self.mlp = nn.Sequential(*layers)
        flat = cfg.chunk * cfg.motion_dim
        self.head: nn.Module
        if cfg.head == "flow":
            self.head = FlowHead(width, flat, cfg.flow_width, cfg.flow_steps)
        else:
            self.head = MixtureHead(width, flat, cfg.modes, cfg.min_std)
        binary = cfg.gripper == "binary"
        self.gripper = nn.Linear(width, cfg.chunk) if binary else None  # logits of "closed"

    def features(self, images: torch.Tensor) -> torch.Tensor:
        """Images (B, 3N, H, W) from :func:`frames_to_tensor` -> the head's input (B, F)."""
        return self.mlp(self.encoder(images))

    def forward(self, images: torch.Tensor) -> Mixture:
        """The mixture over flat motion chunks (B, K * motion_dim) (mixture heads only)."""
        return self.mixture(self.features(images))

    def mixture(self, features: torch.Tensor) -> Mixture:
        """The head's mixture for features from :meth:`features` (mixture heads only)."""
        if isinstance(self.head, FlowHead):
            raise TypeError("a flow head has no closed-form mixture; use loss() and act()")
        return self.head(features)

    def chunk(self, motion: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        """Flat motion chunks (B, K * motion_dim) -> whole chunks (B, K, 7), the binary
        gripper's probabilities of staying closed appended as commands."""
        cfg = self.config
        steps = motion.reshape(motion.shape[0], cfg.chunk, cfg.motion_dim)
        if self.gripper is None:
            return steps
        closed = torch.sigmoid(self.gripper(features)).to(steps.dtype)
        command = GRIPPER_OPEN + (GRIPPER_CLOSED - GRIPPER_OPEN) * closed
        return torch.cat([steps, command[:, :, None]], dim=-1)

    def loss(
        self,
        images: torch.Tensor,
        actions: torch.Tensor,
        mask: torch.Tensor,
        rng: np.random.Generator,
    ) -> torch.Tensor:
        """Per-sample training loss (B,) of chunks (B, K, 7) with masks (B, K).

        Mixture heads: the negative log-likelihood over the real steps. Flow head: the
        flow-matching error, its noise and times drawn from ``rng``.
        """
        b = actions.shape[0]
        motion = actions[:, :, : self.config.motion_dim]
        flat = motion.reshape(b, -1)
        dims = mask[:, :, None].expand(motion.shape).reshape(b, -1)
        features = self.features(images)
        if isinstance(self.head, FlowHead):
            loss = self.head.loss(features, flat, dims, rng)
        else:
            loss = -self.head(features).log_prob(flat, dims)
        if self.gripper is None:
            return loss
        return loss + self._gripper_loss(features, actions[:, :, -1], mask)

    def _gripper_loss(
        self, features: torch.Tensor, commands: torch.Tensor, mask: torch.Tensor
    ) -> torch.Tensor:
        """Cross-entropy (B,) of the gripper's logits against the commands, over real steps."""
        assert self.gripper is not None
        closed = ((commands - GRIPPER_OPEN) / (GRIPPER_CLOSED - GRIPPER_OPEN)).clamp(0.0, 1.0)
        logits = self.gripper(features).to(commands.dtype)
        per_step = F.binary_cross_entropy_with_logits(logits, closed, reduction="none")
        return (per_step * mask).sum(dim=-1)

    def act(
        self, images: torch.Tensor, mode: ModeChoice, generator: torch.Generator
    ) -> torch.Tensor:
        """Low-noise chunks (B, K, 7): a mixture's chosen component, or the integrated flow
        (with a binary gripper, its probability of staying closed as the command)."""
        features = self.features(images)
        if isinstance(self.head, FlowHead):
            flat = self.head.sample(features, mode, generator)
        else:
            flat = self.head(features).low_noise_action(mode, generator)
        return self.chunk(flat, features)


def decay_groups(net: nn.Module, weight_decay: float) -> list[dict]:
    """AdamW parameter groups: decay on convolution and linear weights, none elsewhere
    (biases, normalisation gains, keypoint projections' biases)."""
    decay, no_decay = [], []
    for module in net.modules():
        for name, param in module.named_parameters(recurse=False):
            is_weight = name == "weight" and isinstance(module, (nn.Conv2d, nn.Linear))
            (decay if is_weight else no_decay).append(param)
    return [
        {"params": decay, "weight_decay": weight_decay},
        {"params": no_decay, "weight_decay": 0.0},
    ]
