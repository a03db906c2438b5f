"""policy.json and its tensor files as one record: edits, damage, divergence and old formats
are refused in one line, and the last good checkpoint stays."""

from __future__ import annotations

import json

import pytest
import torch
from safetensors.torch import load_file, save_file

from pvp.errors import CheckpointError, ConfigError, DivergedError
from pvp.policy import train as train_module
from pvp.policy.checkpoint import OPTIMIZER_FILE, load_network, read_meta, save_checkpoint
from pvp.policy.network import PolicyNetwork
from pvp.policy.train import pinned_torch, train_policy

from .conftest import write_demos
from .test_train import ci_spec


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_demos(tmp_path_factory.mktemp("data") / "d.hdf5", [6, 5, 7, 6, 5])


def _edit(folder, change) -> None:
    path = folder / "policy.json"
    content = json.loads(path.read_text())
    change(content)
    path.write_text(json.dumps(content))


def _one_line(exc: pytest.ExceptionInfo, *words: str) -> None:
    text = str(exc.value)
    assert "\n" not in text, text
    for word in words:
        assert word in text, text


@pytest.mark.parametrize(
    ("change", "word"),
    [
        (lambda c: c["spec"]["network"].update(image_size=48), "image_size: 32 vs 48"),
        (lambda c: c["spec"]["network"].update(frames=3), "frames: 4 vs 3"),
        (lambda c: c["stats"]["mean"].__setitem__(0, 1.0), "stats mean"),
    ],
)
def test_an_edit_of_what_the_weights_depend_on_is_refused(tmp_path, data, change, word):
    folder = train_policy(ci_spec(data, 3, steps=10), tmp_path / "run", device="cpu").folder
    load_network(folder)
    _edit(folder, change)
    with pytest.raises(CheckpointError) as info:
        load_network(folder)
    _one_line(info, word, "does not fit the policy.json beside it")


def test_a_damaged_optimizer_is_refused_on_resume(tmp_path, data):
    folder = tmp_path / "run"
    train_policy(ci_spec(data, 3, steps=20), folder, device="cpu")
    path = folder / OPTIMIZER_FILE
    tensors = {k: torch.full_like(v, float("nan")) for k, v in load_file(path).items()}
    save_file(tensors, path)  # a whole, readable file of NaNs
    with pytest.raises(CheckpointError) as info:
        train_policy(ci_spec(data, 3, steps=40), folder, device="cpu")
    _one_line(info, "optimizer.safetensors does not match policy.json")
    # Even with its hash written into policy.json, NaN moments do not resume.
    from pvp.policy.checkpoint import _sha256

    _edit(folder, lambda c: c.update(optimizer_sha256=_sha256(path)))
    with pytest.raises(CheckpointError) as info:
        train_policy(ci_spec(data, 3, steps=40), folder, device="cpu")
    _one_line(info, "is not finite")
    assert read_meta(folder).step == 20


def test_a_non_finite_loss_stops_training_and_keeps_the_last_checkpoint(
    tmp_path, data, monkeypatch
):
    folder = tmp_path / "run"
    real = PolicyNetwork.loss
    steps = []

    def blows_up(self, *args):
        loss = real(self, *args)
        if self.training:
            steps.append(1)
            if len(steps) >= 25:
                return loss * float("nan")
        return loss

    monkeypatch.setattr(PolicyNetwork, "loss", blows_up)
    with pytest.raises(DivergedError) as info:
        train_policy(ci_spec(data, 3, steps=40), folder, device="cpu")
    _one_line(info, "the loss at step 25 is nan", "the checkpoint at step 20 is kept")
    assert len(steps) == 25  # it stopped at once
    monkeypatch.undo()
    assert read_meta(folder).step == 20
    load_network(folder)
    assert train_policy(ci_spec(data, 3, steps=40), folder, device="cpu").resumed_from == 20


def test_weights_that_are_not_finite_are_never_written(tmp_path, data):
    folder = tmp_path / "run"
    first = train_policy(ci_spec(data, 3, steps=10), folder, device="cpu")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    net = load_network(folder)
    with torch.no_grad():
        next(net.parameters()).fill_(float("inf"))
    optimizer = torch.optim.AdamW(net.parameters())
    with pytest.raises(DivergedError) as info:
        save_checkpoint(folder, net, optimizer, first.meta)
    _one_line(info, "is not finite", "the checkpoint at step 10 is kept")
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_a_policy_of_the_older_format_is_refused_in_one_line(tmp_path, data):
    folder = train_policy(ci_spec(data, 3, steps=10), tmp_path / "run", device="cpu").folder
    _edit(folder, lambda c: c.update(format="pvp-workbench-policy/1"))
    with pytest.raises(CheckpointError) as info:
        read_meta(folder)
    _one_line(info, "older format (pvp-workbench-policy/1", "train it again")


def test_torch_is_pinned_once_and_a_pin_of_another_count_is_refused():
    before = torch.get_num_threads()
    with pinned_torch(1):
        assert torch.get_num_threads() == 1 and torch.are_deterministic_algorithms_enabled()
        with pinned_torch(1):  # a run inside a study's pin changes nothing
            assert train_module._pinned_threads == [1]
        assert torch.are_deterministic_algorithms_enabled()
        with pytest.raises(ConfigError, match="pinned to 1 threads"), pinned_torch(2):
            pass
    assert torch.get_num_threads() == before and train_module._pinned_threads == []
