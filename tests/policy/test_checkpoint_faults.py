"""A checkpoint is written as one unit: a save that fails or is killed at any point leaves a
whole checkpoint, the last good one or the new one, that loads and resumes to the weights of
an uninterrupted run; a second run of one folder is refused."""

from __future__ import annotations

import dataclasses
import os
import signal
import sys
from pathlib import Path

import pytest
from safetensors import SafetensorError

import pvp.policy.checkpoint as checkpoint
from pvp.errors import OutputError
from pvp.policy.checkpoint import RunSpec, load_network, read_meta
from pvp.policy.config import preset
from pvp.policy.sources import DataPart
from pvp.policy.train import train_policy
from tests.processes import spawn
from tests.test_locks import hold_lock
from workbench.cli import main

from .conftest import write_demos

ROOT = Path(__file__).resolve().parents[2]


def ci_spec(data: Path, steps: int) -> RunSpec:
    p = preset("ci", "gaussian")
    return RunSpec(
        (DataPart(str(data), 3),), "ci", p.network, dataclasses.replace(p.train, steps=steps)
    )


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    return write_demos(tmp_path_factory.mktemp("data") / "d.hdf5", [6, 5, 7, 6, 5])


@pytest.fixture(scope="module")
def whole(data, tmp_path_factory) -> str:
    """The weights' sha256 of an uninterrupted 40-step run (checkpoints at 20 and 40)."""
    folder = tmp_path_factory.mktemp("whole") / "run"
    return train_policy(ci_spec(data, 40), folder, device="cpu").meta.weights_sha256


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


FULL = OSError(28, "No space left on device")
BEFORE_THE_SWITCH = {
    "weights": ("save_file", 1, SafetensorError("Error while serializing: IoError(No space)")),
    "optimizer": ("save_file", 2, SafetensorError("Error while serializing: IoError(No space)")),
    "policy.json": ("_fsync", 3, FULL),
    "switch": ("replace", 1, FULL),
}


@pytest.mark.parametrize("where", list(BEFORE_THE_SWITCH))
def test_a_save_that_fails_keeps_the_last_checkpoint(tmp_path, monkeypatch, data, whole, where):
    folder = tmp_path / "run"
    train_policy(ci_spec(data, 20), folder, device="cpu")
    before = _files(folder)
    name, n, exc = BEFORE_THE_SWITCH[where]
    target = checkpoint.os if name == "replace" else checkpoint
    monkeypatch.setattr(target, name, _failing(getattr(target, name), n, exc))
    with pytest.raises(OutputError) as info:
        train_policy(ci_spec(data, 40), folder, device="cpu")
    assert str(info.value).startswith(f"cannot write the checkpoint in {folder}: ")
    assert "\n" not in str(info.value)
    monkeypatch.undo()
    assert _files(folder) == before and sorted(os.listdir(folder)) == sorted(before)
    assert read_meta(folder).step == 20
    load_network(folder)
    resumed = train_policy(ci_spec(data, 40), folder, device="cpu")
    assert resumed.resumed_from == 20 and resumed.meta.weights_sha256 == whole


def _failing(real, n: int, exc: BaseException):
    calls = []

    def failing(*args, **kwargs):
        calls.append(args)
        if len(calls) == n:
            raise exc
        return real(*args, **kwargs)

    return failing


def test_a_move_that_fails_after_the_switch_leaves_the_new_checkpoint(
    tmp_path, monkeypatch, data, whole
):
    folder = tmp_path / "run"
    train_policy(ci_spec(data, 20), folder, device="cpu")
    # The switch is the first replace, the weights' move the second: the optimizer's fails.
    monkeypatch.setattr(checkpoint.os, "replace", _failing(checkpoint.os.replace, 3, FULL))
    with pytest.raises(OutputError, match="cannot write the checkpoint"):
        train_policy(ci_spec(data, 40), folder, device="cpu")
    monkeypatch.undo()
    meta = read_meta(folder)  # policy.json is the new one's, read from the switched folder
    assert meta.step == 40 and meta.weights_sha256 == whole
    load_network(folder)
    again = train_policy(ci_spec(data, 40), folder, device="cpu")
    assert again.resumed_from == 40 and again.meta.weights_sha256 == whole
    assert sorted(os.listdir(folder)) == ["loss.png", *sorted(checkpoint.CHECKPOINT_FILES)]


def test_a_first_save_that_fails_leaves_nothing_that_blocks_the_rerun(tmp_path, monkeypatch, data):
    folder = tmp_path / "run"
    monkeypatch.setattr(checkpoint, "save_file", _failing(checkpoint.save_file, 2, FULL))
    with pytest.raises(OutputError, match="No space left on device"):
        train_policy(ci_spec(data, 20), folder, device="cpu")
    monkeypatch.undo()
    assert not folder.exists()
    assert train_policy(ci_spec(data, 20), folder, device="cpu").resumed_from == 0


def test_a_lone_weights_file_of_a_first_save_cut_short_is_cleared(tmp_path, data):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "policy.safetensors").write_bytes(b"half")
    (folder / ".policy.json.tmp").write_text("{")
    assert train_policy(ci_spec(data, 20), folder, device="cpu").resumed_from == 0
    assert sorted(os.listdir(folder)) == ["loss.png", *sorted(checkpoint.CHECKPOINT_FILES)]


KILLED = """
import dataclasses, os, signal, sys
import pvp.policy.checkpoint as checkpoint
from pvp.policy.config import preset
from pvp.policy.train import train_policy

data, folder, where = sys.argv[1:]
p = preset("ci", "gaussian")
train = dataclasses.replace(p.train, steps=40)
spec = checkpoint.RunSpec((checkpoint.DataPart(data, 3),), "ci", p.network, train)
real = os.replace

def replace(src, dst):
    # the switch renames the staged folder; the moves that follow carry single files
    moving = os.path.basename(os.path.dirname(src)) == checkpoint.SWITCHED
    if where == "at the switch" and os.path.basename(dst) == checkpoint.SWITCHED:
        os.kill(os.getpid(), signal.SIGKILL)
    real(src, dst)
    if where == "between the moves" and moving:
        os.kill(os.getpid(), signal.SIGKILL)

checkpoint.os.replace = replace
train_policy(spec, folder, device="cpu")
"""


@pytest.mark.parametrize("where", ["at the switch", "between the moves"])
def test_a_save_killed_by_sigkill_leaves_a_whole_checkpoint(tmp_path, data, whole, where):
    folder = tmp_path / "run"
    train_policy(ci_spec(data, 20), folder, device="cpu")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = spawn([sys.executable, "-c", KILLED, str(data), str(folder), where], env=env)
    assert proc.wait(timeout=300) == -signal.SIGKILL
    step = 20 if where == "at the switch" else 40
    meta = read_meta(folder)
    assert meta.step == step
    load_network(folder, meta)  # the weights match the policy.json read
    resumed = train_policy(ci_spec(data, 40), folder, device="cpu")
    assert resumed.resumed_from == step and resumed.meta.weights_sha256 == whole
    assert sorted(os.listdir(folder)) == ["loss.png", *sorted(checkpoint.CHECKPOINT_FILES)]


def test_a_run_folder_another_run_writes_is_refused_untouched(tmp_path, data, capsys):
    folder = tmp_path / "run"
    train_policy(ci_spec(data, 20), folder, device="cpu")
    before = _files(folder)
    holder = hold_lock(folder / checkpoint.LOCK_FILE)
    with pytest.raises(OutputError, match=f"--out {folder} is being written by another run"):
        train_policy(ci_spec(data, 40), folder, device="cpu")
    args = ["train", "--data", str(data), "--demos", "3", "--preset", "ci", "--out", str(folder)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is being written by another run" in err, err
    assert _files(folder) == {**before, checkpoint.LOCK_FILE: f"{holder.pid}\n".encode()}
    holder.stdin.close()
    assert holder.wait(timeout=30) == 0
    assert train_policy(ci_spec(data, 40), folder, device="cpu").resumed_from == 20


def test_a_loss_curve_on_a_full_disk_is_one_line(tmp_path, monkeypatch, data):
    import matplotlib.figure

    def full(self, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full)
    folder = tmp_path / "run"
    with pytest.raises(OutputError, match=r"cannot write .*loss\.png: No space left on device"):
        train_policy(ci_spec(data, 20), folder, device="cpu")
    monkeypatch.undo()
    assert sorted(os.listdir(folder)) == sorted(checkpoint.CHECKPOINT_FILES)
    assert train_policy(ci_spec(data, 20), folder, device="cpu").resumed_from == 20
