"""``train`` and ``eval`` through the command line: one-line errors, exit 2, nothing touched."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
import torch
from safetensors import safe_open
from safetensors.torch import load_file, save_file

import pvp.evaluation.starts
from tests.policy.conftest import write_demos
from workbench.cli import main


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())} if folder.exists() else {}


def _one_line_error(capsys, *words: str) -> None:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err, err


def _train(data: Path, out: Path, *extra: str) -> int:
    return main(
        [
            "train",
            "--data",
            str(data),
            "--demos",
            "3",
            "--preset",
            "ci",
            "--steps",
            "10",
            "--out",
            str(out),
            *extra,
        ]
    )


@pytest.fixture
def data(tmp_path) -> Path:
    return write_demos(tmp_path / "d.hdf5", [5, 6, 5, 4, 6])


@pytest.mark.parametrize("demos", ["0", "-2", "9"])
def test_train_refuses_demo_counts_the_file_cannot_give(data, tmp_path, capsys, demos):
    args = ["train", "--data", str(data), "--demos", demos, "--preset", "ci", "--out"]
    assert main([*args, str(tmp_path / "run")]) == 2
    _one_line_error(capsys, "--demos")
    assert not (tmp_path / "run").exists()


def test_train_mixes_files_given_with_a_count_each(data, tmp_path, capsys):
    other = write_demos(tmp_path / "e.hdf5", [5, 6, 5, 4], seed=3)
    base = ["train", "--preset", "ci", "--steps", "10"]
    argv = [*base, "--data", f"{data}:2", "--data", str(other), "--demos", "3"]
    assert main([*argv, "--out", str(tmp_path / "run")]) == 0
    assert "5 demos" in capsys.readouterr().out
    meta = json.loads((tmp_path / "run" / "policy.json").read_text())
    assert [(d["path"], d["demos"]) for d in meta["data"]] == [
        (str(data.resolve()), 2),
        (str(other.resolve()), 3),
    ]
    assert meta["spec"]["segment"] == "expert"
    for bad, words in (
        (["--data", str(data)], "needs a count"),
        (["--data", f"{data}:2", "--data", f"{data}:3"], "given twice"),
    ):
        out = tmp_path / "refused"
        assert main([*base, *bad, "--out", str(out)]) == 2
        _one_line_error(capsys, words)
        assert not out.exists()


def test_train_refuses_a_file_that_is_not_a_dataset(tmp_path, capsys):
    bogus = tmp_path / "notes.hdf5"
    bogus.write_text("not hdf5")
    assert _train(bogus, tmp_path / "run") == 2
    _one_line_error(capsys, "not a pvp-workbench dataset")
    assert bogus.read_text() == "not hdf5" and not (tmp_path / "run").exists()


def test_train_refuses_an_out_holding_another_run_and_resumes_its_own(data, tmp_path, capsys):
    out = tmp_path / "run"
    assert _train(data, out) == 0
    before = _snapshot(out)
    assert _train(data, out, "--policy", "gaussian") == 2
    _one_line_error(capsys, "another run")
    assert _snapshot(out) == before
    assert _train(data, out) == 0  # the same command again: already done, nothing changes
    assert json.loads((out / "policy.json").read_text())["step"] == 10
    assert _train(data, out, "--steps", "20") == 0  # a longer run continues this one
    assert json.loads((out / "policy.json").read_text())["step"] == 20


def test_eval_refuses_damaged_or_missing_checkpoints(data, tmp_path, capsys):
    out = tmp_path / "run"
    assert _train(data, out) == 0
    capsys.readouterr()
    assert main(["eval", "--ckpt", str(tmp_path / "nothing"), "--rollouts", "1"]) == 2
    _one_line_error(capsys, "holds no policy")
    weights = out / "policy.safetensors"
    blob = bytearray(weights.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    weights.write_bytes(bytes(blob))
    before = _snapshot(out)
    assert main(["eval", "--ckpt", str(out), "--rollouts", "1"]) == 2
    _one_line_error(capsys, "does not match")
    weights.unlink()
    assert main(["eval", "--ckpt", str(out), "--rollouts", "1"]) == 2
    _one_line_error(capsys, "missing")
    assert _snapshot(out) == {k: v for k, v in before.items() if k != "policy.safetensors"}


def test_eval_refuses_weights_of_another_network(data, tmp_path, capsys):
    ci, other = tmp_path / "ci", tmp_path / "other"
    assert _train(data, ci) == 0
    assert _train(data, other, "--policy", "gaussian") == 0
    # The gaussian run's weights behind the mixture run's policy.json (hash updated to match).
    meta = json.loads((ci / "policy.json").read_text())
    (ci / "policy.safetensors").write_bytes((other / "policy.safetensors").read_bytes())
    meta["weights_sha256"] = json.loads((other / "policy.json").read_text())["weights_sha256"]
    (ci / "policy.json").write_text(json.dumps(meta))
    capsys.readouterr()
    assert main(["eval", "--ckpt", str(ci), "--rollouts", "1"]) == 2
    _one_line_error(capsys, "does not fit")
    assert not (ci / "eval.json").exists()


def test_eval_refuses_weights_that_are_not_finite(data, tmp_path, capsys):
    out = tmp_path / "run"
    assert _train(data, out) == 0
    weights = out / "policy.safetensors"
    tensors = load_file(str(weights))
    with safe_open(str(weights), framework="pt") as f:
        seal = f.metadata()  # what network the weights are: kept, as a diverged run keeps it
    name = next(n for n, t in sorted(tensors.items()) if t.is_floating_point())
    tensors[name] = torch.full_like(tensors[name], float("nan"))
    save_file(tensors, str(weights), metadata=seal)  # as a diverged run would write it
    meta = json.loads((out / "policy.json").read_text())
    meta["weights_sha256"] = hashlib.sha256(weights.read_bytes()).hexdigest()
    (out / "policy.json").write_text(json.dumps(meta))
    capsys.readouterr()
    assert main(["eval", "--ckpt", str(out), "--rollouts", "1"]) == 2
    _one_line_error(capsys, "not finite", name)
    assert not (out / "eval.json").exists()


def test_eval_refuses_action_stats_that_are_not_finite(data, tmp_path, capsys):
    out = tmp_path / "run"
    assert _train(data, out) == 0
    meta = json.loads((out / "policy.json").read_text())
    meta["stats"]["std"][0] = float("nan")
    (out / "policy.json").write_text(json.dumps(meta))
    capsys.readouterr()
    assert main(["eval", "--ckpt", str(out), "--rollouts", "1"]) == 2
    _one_line_error(capsys, "damaged", "not finite")
    assert not (out / "eval.json").exists()


def test_eval_refuses_an_out_it_cannot_write_before_any_rollout(
    data, tmp_path, capsys, monkeypatch
):
    out = tmp_path / "run"
    assert _train(data, out) == 0
    capsys.readouterr()

    def no_starts(*args, **kwargs):
        raise AssertionError("starts were drawn before --out was checked")

    monkeypatch.setattr(pvp.evaluation.starts, "make_starts", no_starts)
    assert main(["eval", "--ckpt", str(out), "--rollouts", "1", "--out", "/proc/x.json"]) == 2
    _one_line_error(capsys, "/proc", "not writable")


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--rollouts", "0"], "--rollouts"),
        (["--seed", "-1"], "--seed"),
        (["--horizon", "0"], "--horizon"),
    ],
)
def test_eval_refuses_bad_settings_before_drawing_starts(data, tmp_path, capsys, args, word):
    out = tmp_path / "run"
    assert _train(data, out) == 0
    capsys.readouterr()
    assert main(["eval", "--ckpt", str(out), *args]) == 2
    _one_line_error(capsys, word)
    assert not (out / "eval.json").exists()
