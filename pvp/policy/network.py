"""The policy network: stacked wrist frames -> encoder -> MLP -> action mixture."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from pvp.policy.config import NetworkConfig
from pvp.policy.encoders import build_encoder
from pvp.policy.heads import Mixture, MixtureHead


def frames_to_tensor(frames: np.ndarray) -> torch.Tensor:
    """uint8 frames (B, N, H, W, 3), oldest first -> float (B, 3N, H, W) in [-1, 1]."""
    x = torch.from_numpy(np.ascontiguousarray(frames))
    b, n, h, w, c = x.shape
    x = x.permute(0, 1, 4, 2, 3).reshape(b, n * c, h, w)
    return x.to(torch.float32).div_(127.5).sub_(1.0)


class PolicyNetwork(nn.Module):
    """pi(a | o): four stacked frames in, a Gaussian mixture over normalised actions out."""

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
        self.head = MixtureHead(width, cfg.action_dim, cfg.modes, cfg.min_std)

    def forward(self, images: torch.Tensor) -> Mixture:
        """Images (B, 3N, H, W) from :func:`frames_to_tensor` -> the action mixture."""
        return self.head(self.mlp(self.encoder(images)))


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
