"""The action mixture: its likelihood, its low-noise actions, and what each head can fit."""

from __future__ import annotations

import math

import numpy as np
import torch

from pvp.policy.heads import LOW_NOISE_STD, Mixture, MixtureHead


def test_mixture_log_likelihood_matches_the_closed_form():
    # Two modes in two dimensions: p(a) = sum_k w_k prod_d N(a_d; mu_kd, s_kd).
    means = torch.tensor([[[0.0, 1.0], [2.0, -1.0]]], dtype=torch.float64)
    stds = torch.tensor([[[0.5, 1.0], [2.0, 0.25]]], dtype=torch.float64)
    logits = torch.tensor([[0.3, -0.7]], dtype=torch.float64)
    a = torch.tensor([[0.4, 0.2]], dtype=torch.float64)
    weights = np.exp([0.3, -0.7]) / np.exp([0.3, -0.7]).sum()

    def normal(x, mu, s):
        return math.exp(-0.5 * ((x - mu) / s) ** 2) / (s * math.sqrt(2 * math.pi))

    expected = math.log(
        weights[0] * normal(0.4, 0.0, 0.5) * normal(0.2, 1.0, 1.0)
        + weights[1] * normal(0.4, 2.0, 2.0) * normal(0.2, -1.0, 0.25)
    )
    got = float(Mixture(means, stds, logits).log_prob(a)[0])
    assert abs(got - expected) < 1e-12


def test_one_mode_is_the_diagonal_gaussian():
    head = MixtureHead(3, 4, modes=1, min_std=1e-4)
    mix = head(torch.randn(5, 3))
    a = torch.randn(5, 4)
    normal = torch.distributions.Normal(mix.means[:, 0], mix.stds[:, 0])
    assert torch.allclose(mix.log_prob(a), normal.log_prob(a).sum(-1), atol=1e-6)


def _fit(head: MixtureHead, features: torch.Tensor, actions: torch.Tensor, steps: int) -> None:
    opt = torch.optim.Adam(head.parameters(), lr=1e-2)
    for _ in range(steps):
        loss = -head(features).log_prob(actions).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()


def test_a_bimodal_target_is_fitted_by_the_mixture_and_averaged_by_the_gaussian():
    # One observation, two equally likely actions: +1 and -1 in every dimension.
    torch.manual_seed(0)
    n = 256
    features = torch.ones(n, 4)
    signs = torch.where(torch.arange(n) % 2 == 0, 1.0, -1.0)[:, None]
    actions = signs * torch.ones(n, 2)
    gmm, gaussian = MixtureHead(4, 2, 5, 1e-4), MixtureHead(4, 2, 1, 1e-4)
    _fit(gmm, features, actions, 1500)
    _fit(gaussian, features, actions, 1500)

    g = torch.Generator().manual_seed(1)
    with torch.no_grad():
        mixed = gmm(features[:200]).low_noise_action("sample", g)
        mean = gaussian(features[:1]).low_noise_action("sample", g)
    # The Gaussian acts at the average of the two modes, an action no demo took.
    assert float(mean.abs().max()) < 0.1
    # The mixture acts at one of the demonstrated actions each time, and at both over time.
    assert float((mixed.abs() - 1.0).abs().max()) < 0.05
    share_plus = float((mixed[:, 0] > 0).double().mean())
    assert 0.3 < share_plus < 0.7


def test_low_noise_actions_are_repeatable_under_a_seed_and_differ_across_seeds():
    torch.manual_seed(0)
    head = MixtureHead(3, 7, 5, 1e-4)
    features = torch.randn(64, 3)
    with torch.no_grad():
        mix = head(features)
        a1 = mix.low_noise_action("sample", torch.Generator().manual_seed(7))
        a2 = mix.low_noise_action("sample", torch.Generator().manual_seed(7))
        a3 = mix.low_noise_action("sample", torch.Generator().manual_seed(8))
        best = mix.low_noise_action("likeliest", torch.Generator().manual_seed(9))
    assert torch.equal(a1, a2)
    assert not torch.equal(a1, a3)
    # The chosen component's mean, disturbed by no more than the low-noise std allows.
    k = mix.logits.argmax(-1)
    assert float((best - mix.means[torch.arange(64), k]).abs().max()) < 6 * LOW_NOISE_STD
