"""Action heads: a Gaussian mixture over normalised actions, with one mode for the Gaussian.

The head maps features to K means, K per-dimension standard deviations (softplus plus a
minimum, as robomimic's BC-GMM does) and K mixture logits. The unimodal Gaussian is the same
head with K = 1, so both policies share one likelihood:

    log p(a) = logsumexp_k [ log softmax(logits)_k + sum_d log N(a_d; mu_kd, sigma_kd) ]

At rollout time the standard deviations are set to a tiny value (low-noise evaluation): the
Gaussian then acts at its mean, exactly a policy trained with squared error would; the mixture
still picks a mode, by sampling the mixture weights or by taking the likeliest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from pvp.policy.config import MODE_CHOICES, ModeChoice

__all__ = [
    "MODE_CHOICES",
    "ModeChoice",
]  # defined with the settings: the CLI reads them without torch
LOW_NOISE_STD = 1e-4  # the "arbitrarily small" rollout std, in normalised action units
_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class Mixture:
    """Parameters of a batch of Gaussian mixtures.

    Attributes:
        means: (B, K, D).
        stds: (B, K, D), positive.
        logits: (B, K) unnormalised log weights.
    """

    means: torch.Tensor
    stds: torch.Tensor
    logits: torch.Tensor

    def log_prob(self, actions: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """Log-likelihood (B,) of actions (B, D) under each sample's mixture.

        Args:
            actions: (B, D); a chunk of K actions is flattened to D = K * 7.
            mask: (B, D), 1 where the target is real and 0 where it is padding past an
                episode's end (those dimensions are left out of every component's density).
        """
        z = (actions[:, None, :] - self.means) / self.stds
        per_mode = -0.5 * (z * z + _LOG_2PI) - torch.log(self.stds)
        if mask is not None:
            per_mode = per_mode * mask[:, None, :]
        return torch.logsumexp(F.log_softmax(self.logits, dim=-1) + per_mode.sum(-1), dim=-1)

    def low_noise_action(self, mode: ModeChoice, generator: torch.Generator) -> torch.Tensor:
        """An action (B, D) with every std set to :data:`LOW_NOISE_STD`.

        Args:
            mode: ``"sample"`` draws the component from the mixture weights; ``"likeliest"``
                takes the heaviest one.
            generator: Source of the draws (a seeded generator makes rollouts repeatable).
        """
        return self.component_action(self.choose(mode, generator), generator)

    def mean(self) -> torch.Tensor:
        """The mixture's mean (B, D): its components' means weighted by their weights."""
        weights = torch.softmax(self.logits, dim=-1)
        return (weights[:, :, None] * self.means).sum(dim=1)

    def choose(self, mode: ModeChoice, generator: torch.Generator) -> torch.Tensor:
        """Each sample's component (B,): drawn by weight (``"sample"``) or the heaviest."""
        if mode == "likeliest":
            return self.logits.argmax(dim=-1)
        probs = torch.softmax(self.logits, dim=-1)
        return torch.multinomial(probs, 1, generator=generator)[:, 0]

    def component_action(self, k: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """The low-noise action (B, D) of each sample's component ``k`` (B,)."""
        chosen = self.means[torch.arange(self.means.shape[0]), k]
        noise = torch.randn(chosen.shape, generator=generator, dtype=chosen.dtype)
        return chosen + LOW_NOISE_STD * noise


class MixtureHead(nn.Module):
    """Features (B, F) -> :class:`Mixture` over (B, D) actions with ``modes`` components."""

    def __init__(self, in_dim: int, action_dim: int, modes: int, min_std: float) -> None:
        super().__init__()
        self.action_dim, self.modes, self.min_std = action_dim, modes, min_std
        self.means = nn.Linear(in_dim, modes * action_dim)
        self.scales = nn.Linear(in_dim, modes * action_dim)
        self.logits = nn.Linear(in_dim, modes) if modes > 1 else None

    def forward(self, features: torch.Tensor) -> Mixture:
        b = features.shape[0]
        shape = (b, self.modes, self.action_dim)
        means = self.means(features).reshape(shape)
        stds = F.softplus(self.scales(features).reshape(shape)) + self.min_std
        if self.logits is None:
            logits = torch.zeros((b, 1), dtype=features.dtype)
        else:
            logits = self.logits(features)
        return Mixture(means, stds, logits)
