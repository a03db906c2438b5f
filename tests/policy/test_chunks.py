"""Action chunks: their targets, their likelihood, how rollouts execute them, the flow head."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from pvp.policy.config import ChunkExecution, TrainConfig, learning_rate, preset
from pvp.policy.data import chunk_index
from pvp.policy.flow import FlowHead
from pvp.policy.heads import Mixture
from pvp.policy.network import PolicyNetwork
from pvp.policy.runner import LearnedPolicy, _ChunkQueue
from pvp.policy.train import train_policy

from .test_train import ci_spec


def test_chunk_targets_run_to_the_episode_end_then_repeat_its_last_action_masked():
    rows, mask = chunk_index((3, 2), 3)
    assert rows.tolist() == [[0, 1, 2], [1, 2, 2], [2, 2, 2], [3, 4, 4], [4, 4, 4]]
    assert mask.tolist() == [[1, 1, 1], [1, 1, 0], [1, 0, 0], [1, 1, 0], [1, 0, 0]]


def test_a_masked_dimension_drops_out_of_every_components_density():
    g = torch.Generator().manual_seed(0)
    means = torch.randn((2, 3, 4), generator=g, dtype=torch.float64)
    stds = torch.rand((2, 3, 4), generator=g, dtype=torch.float64) + 0.1
    logits = torch.randn((2, 3), generator=g, dtype=torch.float64)
    actions = torch.randn((2, 4), generator=g, dtype=torch.float64)
    mask = torch.tensor([[1, 1, 0, 0], [1, 1, 1, 0]], dtype=torch.float64)
    got = Mixture(means, stds, logits).log_prob(actions, mask)
    for b, keep in ((0, 2), (1, 3)):
        sub = Mixture(means[b : b + 1, :, :keep], stds[b : b + 1, :, :keep], logits[b : b + 1])
        want = sub.log_prob(actions[b : b + 1, :keep])
        assert torch.allclose(got[b], want[0], atol=1e-12)


def _chunk(gripper: float, k: int = 4, value: float = 0.0) -> np.ndarray:
    c = np.zeros((k, 7))
    c[:, 0] = value
    c[:, 6] = gripper
    return c


def test_ensembling_averages_the_predictions_that_cover_a_step_older_ones_weighing_more():
    queue = _ChunkQueue(3, ChunkExecution("ensemble", decay=0.5))
    for value in (1.0, 2.0, 4.0):  # three chunks whose every action moves x by `value`
        assert queue.wants_prediction()
        queue.add(_chunk(1.0, 3, value))
        action = queue.next_action()
    w = np.exp(0.5 * np.array([2.0, 1.0, 0.0]))  # ages 2, 1, 0
    assert math.isclose(action[0], float((w * [1.0, 2.0, 4.0]).sum() / w.sum()))


def test_one_stray_opening_among_the_chunks_does_not_open_the_hand():
    queue = _ChunkQueue(5, ChunkExecution("ensemble"))
    grippers = []
    for g in (1.0, 1.0, 0.0, 1.0, 1.0, 1.0):  # the third prediction says "open now"
        queue.add(_chunk(g, 5))
        grippers.append(queue.next_action()[6])
    assert min(grippers) > 0.5
    # Without ensembling the same predictions would have opened it at the third step.
    single = _ChunkQueue(1, ChunkExecution("ensemble"))
    single.add(_chunk(0.0, 1))
    assert single.next_action()[6] < 0.5


def test_a_receding_horizon_executes_the_first_k_actions_then_predicts_again():
    queue = _ChunkQueue(4, ChunkExecution("receding", execute=2))
    predicted, taken = [], []
    for step in range(6):
        if queue.wants_prediction():
            predicted.append(step)
            queue.add(np.arange(4 * 7, dtype=float).reshape(4, 7) + 100 * step)
        taken.append(queue.next_action()[0])
    assert predicted == [0, 2, 4]
    assert taken == [0.0, 7.0, 200.0, 207.0, 400.0, 407.0]


def test_the_cosine_schedule_warms_up_then_decays_to_its_floor():
    cfg = TrainConfig(steps=110, lr=1e-3, schedule="cosine", warmup=10, min_lr_ratio=0.1)
    assert math.isclose(learning_rate(cfg, 0), 1e-4)
    assert math.isclose(learning_rate(cfg, 9), 1e-3)
    assert math.isclose(learning_rate(cfg, 60), 1e-4 + 0.9e-3 * 0.5)
    assert math.isclose(learning_rate(cfg, 110), 1e-4)
    assert learning_rate(TrainConfig(lr=3e-4), 500) == 3e-4


@pytest.mark.parametrize("head", ["gmm", "flow"])
def test_a_chunked_policy_acts_one_action_per_step_and_is_seeded(head):
    torch.manual_seed(0)
    net_cfg = dataclasses.replace(preset("ci", head).network, chunk=4)
    net = PolicyNetwork(net_cfg)
    from pvp.policy.data import ActionStats

    stats = ActionStats(np.zeros(7), np.ones(7))
    drawn = ChunkExecution(component="drawn")  # the mixture's mean would not depend on a seed
    policy = LearnedPolicy(net, stats, "sample", drawn)
    frames = np.random.default_rng(0).integers(0, 255, (6, 32, 32, 3), dtype=np.uint8)

    def roll(seed: int) -> np.ndarray:
        policy.reset(seed)
        return np.stack([policy.act(f) for f in frames])

    a, b, c = roll(3), roll(3), roll(4)
    assert a.shape == (6, 7)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_the_flow_head_carries_noise_onto_both_modes_of_a_bimodal_target():
    torch.manual_seed(0)
    head = FlowHead(4, 2, 64, 10)
    opt = torch.optim.Adam(head.parameters(), lr=3e-3)
    rng = np.random.default_rng(0)
    features = torch.ones(256, 4)
    signs = torch.where(torch.arange(256) % 2 == 0, 1.0, -1.0)[:, None]
    actions, mask = signs * torch.ones(256, 2), torch.ones(256, 2)
    for _ in range(1500):
        loss = head.loss(features, actions, mask, rng).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        drawn = head.sample(features[:200], "sample", torch.Generator().manual_seed(1))
    # Each draw lands near one of the demonstrated actions, and both occur.
    assert float((drawn.abs() - 1.0).abs().median()) < 0.15
    share_plus = float((drawn[:, 0] > 0).double().mean())
    assert 0.25 < share_plus < 0.75


@pytest.mark.parametrize(
    ("head", "changes"),
    [
        ("gmm", {"chunk": 3}),
        ("flow", {"chunk": 3}),
        ("gaussian", {"precision": "bfloat16", "schedule": "cosine", "warmup": 5}),
    ],
)
def test_chunked_flow_and_scheduled_runs_resume_exactly(tmp_path, small_dataset, head, changes):
    net_changes = {k: v for k, v in changes.items() if k == "chunk"}
    train_changes = {k: v for k, v in changes.items() if k != "chunk"}

    def spec():
        s = ci_spec(small_dataset, 4, head, steps=40, **train_changes)
        return dataclasses.replace(s, network=dataclasses.replace(s.network, **net_changes))

    whole = train_policy(spec(), tmp_path / "a", device="cpu")

    def stop_after_the_first_checkpoint(progress) -> None:
        if progress.step == 30:  # the checkpoint at 20 is written; 30's is not
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_policy(
            spec(), tmp_path / "b", device="cpu", on_progress=stop_after_the_first_checkpoint
        )
    resumed = train_policy(spec(), tmp_path / "b", device="cpu")
    assert resumed.resumed_from == 20
    assert resumed.meta.val_loss == whole.meta.val_loss
    assert resumed.meta.weights_sha256 == whole.meta.weights_sha256


def test_standardised_keypoints_are_the_plain_positions_standardised_per_sample():
    from pvp.policy.encoders import SpatialSoftmax

    torch.manual_seed(0)
    plain = SpatialSoftmax(6, 5)
    normed = SpatialSoftmax(6, 5, normalise=True)
    normed.load_state_dict(plain.state_dict())
    x = torch.randn(3, 6, 8, 8)
    with torch.no_grad():
        p, n = plain(x), normed(x)
    assert float(p.abs().max()) <= 1.0
    want = (p - p.mean(-1, keepdim=True)) / torch.sqrt(
        p.var(-1, unbiased=False, keepdim=True) + 1e-5
    )
    assert torch.allclose(n, want, atol=1e-5)
    # At initialisation the positions differ little; standardised, they differ far more.
    assert bool((n.std(-1) > 10 * p.std(-1)).all())
