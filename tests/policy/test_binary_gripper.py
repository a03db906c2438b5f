"""A binary gripper channel: the head models the motion, a logistic output the gripper."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from pvp.dataset import open_dataset
from pvp.errors import ConfigError
from pvp.policy.checkpoint import load_network, read_meta
from pvp.policy.config import ChunkExecution, NetworkConfig, network_from_json, preset
from pvp.policy.data import ActionStats, load_demo_set
from pvp.policy.network import PolicyNetwork, frames_to_tensor
from pvp.policy.runner import LearnedPolicy
from pvp.policy.train import train_policy

from .conftest import write_demos
from .test_train import ci_spec


def _binary(head: str = "gmm", chunk: int = 3) -> NetworkConfig:
    return dataclasses.replace(preset("ci", head).network, chunk=chunk, gripper="binary")


def test_the_head_models_the_motion_and_the_chunk_carries_a_closing_probability():
    torch.manual_seed(0)
    net = PolicyNetwork(_binary()).eval()
    x = torch.randn(5, 12, 32, 32)
    with torch.no_grad():
        mixture = net(x)
        chunk = net.act(x, "sample", torch.Generator().manual_seed(0))
    assert mixture.means.shape == (5, 5, 3 * 6)  # five components over three steps of motion
    assert chunk.shape == (5, 3, 7)
    gripper = chunk[:, :, 6]
    assert bool(((gripper > 0.0) & (gripper < 1.0)).all())  # a probability, not a drawn value


def test_the_loss_adds_the_gripper_cross_entropy_over_the_real_steps_only():
    torch.manual_seed(1)
    net = PolicyNetwork(_binary()).eval()
    x = torch.randn(4, 12, 32, 32)
    actions = torch.randn(4, 3, 7)
    actions[:, :, 6] = torch.tensor([1.0, 1.0, 0.0])
    mask = torch.tensor([[1.0, 1.0, 1.0], [1.0, 1.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    rng = np.random.default_rng(0)
    with torch.no_grad():
        loss = net.loss(x, actions, mask, rng)
        features = net.features(x)
        dims = mask[:, :, None].expand(4, 3, 6).reshape(4, -1)
        nll = -net.mixture(features).log_prob(actions[:, :, :6].reshape(4, -1), dims)
        logits = net.gripper(features)
        bce = F.binary_cross_entropy_with_logits(logits, actions[:, :, 6], reduction="none")
    assert torch.allclose(loss, nll + (bce * mask).sum(-1))
    # A padded step's gripper target is left out: changing it changes nothing.
    flipped = actions.clone()
    flipped[2, 1:, 6] = 1.0 - flipped[2, 1:, 6]
    with torch.no_grad():
        assert torch.allclose(net.loss(x, flipped, mask, rng), loss)


def test_a_binary_gripper_learns_when_the_demos_close_and_open(tmp_path):
    # The demos' gripper is closed exactly where the frame's value is above 0.3.
    data = write_demos(tmp_path / "few.hdf5", [5, 5])
    spec = ci_spec(data, 2, "gmm", steps=800, lr=3e-3, shift=0, val_demos=0, batch_size=8)
    spec = dataclasses.replace(spec, network=dataclasses.replace(spec.network, gripper="binary"))
    result = train_policy(spec, tmp_path / "run", device="cpu")
    net = load_network(result.folder).eval()
    stats = read_meta(result.folder).stats
    demo_set, _ = load_demo_set(
        open_dataset(data), (0, 1), 32, 4, 0, stats, chunk=spec.network.chunk
    )
    frames, chunks, _ = demo_set.batch(np.arange(len(demo_set)), None)
    with torch.no_grad():
        chunk = net.act(frames_to_tensor(frames), "sample", torch.Generator().manual_seed(0))
    # Each step's frame shows its own command; later steps of a chunk are random draws.
    assert np.array_equal(chunk[:, 0, 6].numpy() >= 0.5, chunks[:, 0, 6] >= 0.5)
    # The gripper's statistics are the identity: its stored value is the command itself.
    assert (stats.mean[6], stats.std[6]) == (0.0, 1.0)
    assert stats.std[:6].min() > 0 and not np.allclose(stats.mean[:6], 0.0)


@pytest.mark.parametrize("head", ["gmm", "gaussian", "flow"])
def test_every_head_runs_with_a_binary_gripper_and_resumes_exactly(tmp_path, small_dataset, head):
    def spec():
        s = ci_spec(small_dataset, 4, head, steps=40)
        return dataclasses.replace(s, network=dataclasses.replace(s.network, gripper="binary"))

    whole = train_policy(spec(), tmp_path / "a", device="cpu")

    def stop_after_the_first_checkpoint(progress) -> None:
        if progress.step == 30:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_policy(
            spec(), tmp_path / "b", device="cpu", on_progress=stop_after_the_first_checkpoint
        )
    resumed = train_policy(spec(), tmp_path / "b", device="cpu")
    assert resumed.meta.weights_sha256 == whole.meta.weights_sha256
    policy, _ = LearnedPolicy.load(whole.folder, "sample", ChunkExecution(component="nearest"))
    frames = np.random.default_rng(0).integers(0, 255, (5, 32, 32, 3), dtype=np.uint8)
    policy.reset(0)
    acted = np.stack([policy.act(f) for f in frames])
    assert acted.shape == (5, 7) and bool(((acted[:, 6] >= 0) & (acted[:, 6] <= 1)).all())


def test_a_policy_json_without_the_setting_reads_as_the_continuous_channel():
    stored = json.loads(json.dumps(dataclasses.asdict(preset("ci").network)))
    del stored["gripper"]  # written before the setting existed
    assert network_from_json(stored).gripper == "continuous"
    with pytest.raises(ConfigError, match="gripper"):
        NetworkConfig(gripper="sticky")  # type: ignore[arg-type]


def test_unscaled_dimensions_keep_their_units():
    stats = ActionStats(np.array([1.0, 0.8]), np.array([2.0, 0.4])).unscaled([1])
    assert np.array_equal(stats.normalize(np.array([3.0, 1.0])), [1.0, 1.0])
