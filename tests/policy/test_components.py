"""Which mixture component a chunked policy's new prediction takes under temporal ensembling."""

from __future__ import annotations

import dataclasses
from collections import deque

import numpy as np
import pytest
import torch

from pvp.errors import ConfigError
from pvp.policy.config import ChunkExecution, preset
from pvp.policy.data import ActionStats, prepare_frame
from pvp.policy.heads import Mixture
from pvp.policy.network import PolicyNetwork, frames_to_tensor
from pvp.policy.runner import LearnedPolicy, _ChunkQueue

K, D = 4, 7


def _two_mode_policy(component: str | None, mode: str = "sample") -> LearnedPolicy:
    """A ci network whose mixture ignores the frames: component 0 moves +1 on every
    dimension, component 1 moves -1, equally weighted; the other three weigh nothing.
    ``component`` None: the default chunk execution."""
    torch.manual_seed(0)
    cfg = dataclasses.replace(preset("ci", "gmm").network, chunk=K)
    net = PolicyNetwork(cfg)
    head = net.head
    with torch.no_grad():
        head.means.weight.zero_()
        bias = torch.zeros(cfg.modes, K * D)
        bias[0], bias[1] = 1.0, -1.0
        head.means.bias.copy_(bias.reshape(-1))
        head.logits.weight.zero_()
        head.logits.bias.copy_(torch.tensor([0.0, 0.0, -50.0, -50.0, -50.0]))
    stats = ActionStats(np.zeros(D), np.ones(D))
    how = None if component is None else ChunkExecution("ensemble", component=component)
    return LearnedPolicy(net, stats, mode, how)


def _roll(policy: LearnedPolicy, seed: int, steps: int = 12) -> np.ndarray:
    frames = np.random.default_rng(seed).integers(0, 255, (steps, 32, 32, 3), dtype=np.uint8)
    policy.reset(seed)
    return np.stack([policy.act(f) for f in frames])


def test_drawn_components_mix_modes_into_actions_neither_mode_takes():
    policy = _two_mode_policy("drawn")
    actions = np.concatenate([_roll(policy, s) for s in range(4)])
    assert len(set(policy.components)) == 2  # the last rollout switched modes
    # An ensemble of +1 and -1 chunks lands in between, far from both modes.
    assert float(np.abs(np.abs(actions[:, 0]) - 1.0).max()) > 0.3


@pytest.mark.parametrize("component", ["nearest", "first"])
def test_a_committed_component_keeps_every_action_on_one_mode(component):
    policy = _two_mode_policy(component)
    for seed in range(4):
        actions = _roll(policy, seed)
        assert len(set(policy.components)) == 1
        assert np.allclose(np.abs(actions), 1.0, atol=1e-3)


def test_drawn_components_act_exactly_as_the_networks_own_draws():
    policy = _two_mode_policy("drawn")
    net, g = policy.net, torch.Generator().manual_seed(5)
    frames = np.random.default_rng(5).integers(0, 255, (6, 32, 32, 3), dtype=np.uint8)
    got = _roll(policy, 5, steps=6)
    queue, want = _ChunkQueue(K, policy.chunking), []
    history: deque[np.ndarray] = deque(maxlen=4)
    for f in frames:
        small = prepare_frame(f, net.config.image_size)
        history.extend([small] * (4 if not history else 1))
        with torch.no_grad():
            chunk = net.act(frames_to_tensor(np.stack(history)[None]), "sample", g)[0]
        queue.add(chunk.double().numpy())
        want.append(queue.next_action())
    assert np.array_equal(got, np.stack(want))


def test_nearest_takes_the_component_closest_to_the_committed_plan_not_the_heaviest():
    policy = _two_mode_policy("nearest", mode="likeliest")
    policy._chunks.add(np.full((K, D), -0.9))  # the plan so far follows component 1
    means = torch.zeros((1, 5, K * D))
    means[0, 0], means[0, 1] = 1.0, -1.0
    mixture = Mixture(means, torch.ones_like(means), torch.tensor([[5.0, 0.0, 0, 0, 0]]))
    assert policy._component(mixture) == 1
    assert _two_mode_policy("drawn", mode="likeliest")._component(mixture) == 0


def test_the_committed_plan_is_the_ensemble_of_the_earlier_chunks_for_the_coming_steps():
    queue = _ChunkQueue(3, ChunkExecution("ensemble", decay=0.5))
    assert queue.committed_plan() is None
    a = np.arange(3 * D, dtype=float).reshape(3, D)
    b = 100 + a
    queue.add(a)
    queue.next_action()
    queue.add(b)
    queue.next_action()
    plan = queue.committed_plan()
    # Coming step 0: a's row 2 (age 2) and b's row 1 (age 1); step 1: b's row 2 alone.
    w = np.exp(0.5 * np.array([2.0, 1.0]))
    assert plan.shape == (2, D)
    assert np.allclose(plan[0], (w[0] * a[2] + w[1] * b[1]) / w.sum())
    assert np.allclose(plan[1], b[2])


def test_a_receding_horizons_committed_plan_is_the_unexecuted_rest_of_its_chunk():
    queue = _ChunkQueue(4, ChunkExecution("receding", execute=3))
    chunk = np.arange(4 * D, dtype=float).reshape(4, D)
    queue.add(chunk)
    for _ in range(3):
        queue.next_action()
    assert np.array_equal(queue.committed_plan(), chunk[3:])


def test_an_unknown_component_rule_is_refused_naming_the_valid_ones():
    with pytest.raises(ConfigError, match="drawn, nearest, first, mean"):
        ChunkExecution(component="stickiest")


def test_the_mean_rule_acts_on_the_mixtures_weighted_mean():
    means = torch.tensor([[[1.0, 2.0], [3.0, -2.0]]])
    logits = torch.log(torch.tensor([[0.25, 0.75]]))
    mixture = Mixture(means, torch.ones_like(means), logits)
    assert torch.allclose(mixture.mean(), torch.tensor([[2.5, -1.0]]))
    policy = _two_mode_policy("mean")
    actions = _roll(policy, 0)
    assert np.allclose(actions, 0.0, atol=1e-5)  # +1 and -1, weighed equally
    assert policy.components == []


def test_by_default_each_prediction_draws_its_component_so_the_rollouts_seed_matters():
    assert ChunkExecution().component == "drawn"
    policy = _two_mode_policy(None)
    assert not np.array_equal(_roll(policy, 1), _roll(policy, 2))
    mean = _two_mode_policy("mean")  # the mean rule does not depend on the seed
    assert np.array_equal(_roll(mean, 1), _roll(mean, 2))
