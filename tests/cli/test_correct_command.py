"""``correct`` through the command line: refusals before any rollout, and a short run."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from pvp.dataset import open_dataset
from tests.policy.conftest import train_ci_run
from workbench.cli import main


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("correct")
    return train_ci_run(folder)


def _one_line(capsys, *words: str) -> None:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err, err


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--rollouts", "0"], "--rollouts"),
        (["--seed", "-1"], "seed"),
        (["--horizon", "0"], "--horizon"),
    ],
)
def test_bad_settings_are_refused_in_one_line_and_nothing_is_written(
    ckpt, tmp_path, capsys, args, word
):
    out = tmp_path / "fixes.hdf5"
    code = main(["correct", "--ckpt", str(ckpt), "--out", str(out), "--simulated", *args])
    assert code == 2
    _one_line(capsys, word)
    assert not out.exists()


def test_an_existing_file_needs_resume_and_a_text_name_is_refused(ckpt, tmp_path, capsys):
    out = tmp_path / "fixes.hdf5"
    base = ["correct", "--ckpt", str(ckpt), "--simulated", "--rollouts", "1", "--horizon", "8"]
    assert main([*base, "--out", str(out)]) == 0
    assert "of 1 rollouts taken over" in capsys.readouterr().out
    before = out.read_bytes()
    assert main([*base, "--out", str(out)]) == 2
    _one_line(capsys, "--resume")
    assert out.read_bytes() == before
    assert main([*base, "--out", str(tmp_path / "fixes.txt")]) == 2
    _one_line(capsys, "HDF5")
    data = open_dataset(out)
    assert data.meta.source == "correction" and data.num_episodes == 1


def test_the_browser_view_on_a_taken_port_is_refused_before_anything_is_written(
    ckpt, tmp_path, capsys
):
    out = tmp_path / "fixes.hdf5"
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code = main(["correct", "--ckpt", str(ckpt), "--out", str(out), "--port", str(port)])
    assert code == 2
    _one_line(capsys, f"port {port}", "--port")
    assert not out.exists()
