"""Training: it fits, it saves and loads exactly, it resumes exactly, it is seeded."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from pvp.dataset import open_dataset
from pvp.errors import CheckpointError, ConfigError, DatasetError, OutputError
from pvp.policy.checkpoint import (
    CheckpointMeta,
    RunSpec,
    load_network,
    read_meta,
    save_checkpoint,
)
from pvp.policy.config import preset
from pvp.policy.data import ActionStats, DemoSelection, load_demo_set
from pvp.policy.network import PolicyNetwork, frames_to_tensor
from pvp.policy.sources import DataPart, PartRecord
from pvp.policy.train import train_policy
from pvp.seeding import SeedTree

from .conftest import write_demos


def ci_spec(data: Path, demos: int, head: str = "gaussian", **train) -> RunSpec:
    p = preset("ci", head)
    return RunSpec(
        (DataPart(str(data), demos),), "ci", p.network, dataclasses.replace(p.train, **train)
    )


def _predictions(net: PolicyNetwork, data) -> tuple[np.ndarray, np.ndarray, float]:
    """The likeliest chunks and the targets, both (B, K * 7) with padding zeroed, and the
    chunks' mean NLL."""
    frames, chunks, mask = data.batch(np.arange(len(data)), None)
    dims = np.repeat(mask, chunks.shape[-1], axis=1)
    targets = chunks.reshape(len(chunks), -1) * dims
    with torch.no_grad():
        mix = net(frames_to_tensor(frames))
        best = mix.low_noise_action("likeliest", torch.Generator().manual_seed(0))
        nll = float(-mix.log_prob(torch.from_numpy(targets), torch.from_numpy(dims)).mean())
    return best.numpy() * dims, targets, nll


def test_a_tiny_run_overfits_a_handful_of_samples(tmp_path):
    data = write_demos(tmp_path / "few.hdf5", [4, 4])
    spec = ci_spec(
        data,
        2,
        steps=400,
        lr=1e-3,
        shift=0,
        val_demos=0,
        eval_every=50,
        checkpoint_every=400,
        batch_size=8,
    )
    demo_set, _ = load_demo_set(open_dataset(data), (0, 1), 32, 4, 0, chunk=spec.network.chunk)
    with torch.random.fork_rng():
        torch.manual_seed(SeedTree(spec.train.seed).policy_weights_seed())
        fresh = PolicyNetwork(spec.network).eval()
    before, targets, nll_before = _predictions(fresh, demo_set)
    result = train_policy(spec, tmp_path / "run", device="cpu")
    after, _, nll_after = _predictions(load_network(result.folder), demo_set)
    mse_before = float(((before - targets) ** 2).mean())
    mse_after = float(((after - targets) ** 2).mean())
    assert mse_after * 10 <= mse_before
    assert nll_after < nll_before - 5.0  # nats per sample
    assert result.meta.train_loss[-1][1] < result.meta.train_loss[0][1]


def test_save_then_load_gives_bit_identical_outputs(tmp_path):
    cfg = preset("ci", "gmm").network
    torch.manual_seed(3)
    net = PolicyNetwork(cfg).eval()
    opt = torch.optim.AdamW(net.parameters(), lr=1e-4)
    x = torch.randn(6, 12, 32, 32)
    opt.zero_grad()
    (-net(x).log_prob(torch.randn(6, 7 * cfg.chunk)).mean()).backward()
    opt.step()
    stats = ActionStats(np.zeros(7), np.ones(7))
    part = PartRecord(
        "d.hdf5", 1, "0" * 64, "pvp", "none", True, DemoSelection((0,), (), "first 1 placed")
    )
    spec = RunSpec((DataPart("d.hdf5", 1),), "ci", cfg, preset("ci").train)
    save_checkpoint(tmp_path, net, opt, CheckpointMeta(spec, 1, stats, (part,), "dishrack"))
    loaded = load_network(tmp_path)
    with torch.no_grad():
        a, b = net(x), loaded(x)
    for name in ("means", "stds", "logits"):
        assert torch.equal(getattr(a, name), getattr(b, name))


def test_a_resumed_run_ends_exactly_where_an_uninterrupted_one_does(tmp_path, small_dataset):
    whole = train_policy(ci_spec(small_dataset, 4, "gmm", steps=40), tmp_path / "a", device="cpu")
    train_policy(ci_spec(small_dataset, 4, "gmm", steps=20), tmp_path / "b", device="cpu")
    resumed = train_policy(ci_spec(small_dataset, 4, "gmm", steps=40), tmp_path / "b", device="cpu")
    assert resumed.resumed_from == 20
    assert resumed.meta.train_loss == whole.meta.train_loss
    assert resumed.meta.val_loss == whole.meta.val_loss
    assert resumed.meta.weights_sha256 == whole.meta.weights_sha256


def test_training_is_seeded(tmp_path, small_dataset):
    a = train_policy(ci_spec(small_dataset, 4, steps=20, seed=1), tmp_path / "a", device="cpu")
    b = train_policy(ci_spec(small_dataset, 4, steps=20, seed=1), tmp_path / "b", device="cpu")
    c = train_policy(ci_spec(small_dataset, 4, steps=20, seed=2), tmp_path / "c", device="cpu")
    assert a.meta.weights_sha256 == b.meta.weights_sha256
    assert a.meta.weights_sha256 != c.meta.weights_sha256


def test_the_checkpoint_records_data_settings_and_normalisation(tmp_path, small_dataset):
    result = train_policy(ci_spec(small_dataset, 3, steps=10), tmp_path / "run", device="cpu")
    meta = read_meta(result.folder)
    (part,) = meta.data
    assert part.selection.train == (0, 1, 2)
    assert part.selection.val == (3, 4, 5)[: meta.spec.train.val_demos]
    assert part.path == str(small_dataset.resolve())
    train_set, stats = load_demo_set(open_dataset(small_dataset), (0, 1, 2), 32, 4, 0)
    # Normalisation comes from the training demos alone.
    assert np.array_equal(meta.stats.mean, stats.mean)
    # One digest, of every demo the run reads: its training and validation demos.
    everything, _ = load_demo_set(open_dataset(small_dataset), (0, 1, 2, 3, 4, 5), 32, 4, 0)
    assert meta.spec.demos_sha256 == part.sha256 == everything.digest != train_set.digest
    assert {"torch", "numpy", "python"} <= set(meta.versions)
    assert (result.folder / "loss.png").stat().st_size > 1000


def test_a_folder_holding_another_run_is_refused_untouched(tmp_path, small_dataset):
    folder = tmp_path / "run"
    train_policy(ci_spec(small_dataset, 3, steps=10), folder, device="cpu")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    with pytest.raises(CheckpointError, match="another run"):
        train_policy(ci_spec(small_dataset, 4, steps=10), folder, device="cpu")
    with pytest.raises(CheckpointError, match="another run"):
        train_policy(ci_spec(small_dataset, 3, "gmm", steps=10), folder, device="cpu")
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="holds other files"):
        train_policy(ci_spec(small_dataset, 3, steps=10), tmp_path / "other", device="cpu")


@pytest.mark.parametrize("demos", [0, -1, 7])
def test_demo_counts_the_file_cannot_give_are_refused(tmp_path, small_dataset, demos):
    with pytest.raises((ConfigError, DatasetError), match="--demos"):
        train_policy(ci_spec(small_dataset, demos, steps=5), tmp_path / "run", device="cpu")
    assert not (tmp_path / "run").exists()


def test_a_damaged_or_missing_weights_file_is_refused(tmp_path, small_dataset):
    folder = train_policy(ci_spec(small_dataset, 3, steps=10), tmp_path / "r", device="cpu").folder
    weights = folder / "policy.safetensors"
    blob = bytearray(weights.read_bytes())
    blob[-3] ^= 0xFF
    weights.write_bytes(bytes(blob))
    with pytest.raises(CheckpointError, match="does not match"):
        load_network(folder)
    weights.unlink()
    with pytest.raises(CheckpointError, match="missing"):
        load_network(folder)
