"""A study's rerun goes on past a run folder whose checkpoint cannot be resumed: the folder is
moved aside, whole, and the run trained afresh; a folder another run writes is left alone."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import pytest

from analysis.runs import train_afresh_if_broken
from pvp.errors import OutputError
from pvp.policy.checkpoint import LOCK_FILE, RunSpec
from pvp.policy.config import preset
from pvp.policy.sources import DataPart
from tests.policy.conftest import write_demos
from tests.test_locks import hold_lock


def _spec(data: Path) -> RunSpec:
    p = preset("ci", "gaussian")
    return RunSpec(
        (DataPart(str(data), 3),), "ci", p.network, dataclasses.replace(p.train, steps=2)
    )


def test_a_damaged_checkpoint_is_moved_aside_and_the_run_trained_afresh(tmp_path, caplog):
    spec = _spec(write_demos(tmp_path / "d.hdf5", [6, 5, 7, 6]))
    folder = tmp_path / "run" / "policy"
    first = train_afresh_if_broken(spec, folder)
    weights = folder / "policy.safetensors"
    weights.write_bytes(weights.read_bytes()[:-8] + b"\0" * 8)  # no longer what policy.json says
    damaged = weights.read_bytes()
    with caplog.at_level(logging.WARNING, logger="analysis.runs"):
        again = train_afresh_if_broken(spec, folder)
    assert again.resumed_from == 0 and again.meta.weights_sha256 == first.meta.weights_sha256
    aside = tmp_path / "run" / "policy.broken"
    assert (aside / "policy.safetensors").read_bytes() == damaged
    assert f"{folder} cannot be resumed" in caplog.text and str(aside) in caplog.text
    (folder / "policy.json").write_text("{")
    train_afresh_if_broken(spec, folder)
    assert (tmp_path / "run" / "policy.broken-2" / "policy.json").read_text() == "{"


def test_a_folder_another_run_writes_is_not_moved(tmp_path):
    spec = _spec(write_demos(tmp_path / "d.hdf5", [6, 5, 7, 6]))
    folder = tmp_path / "policy"
    folder.mkdir()
    holder = hold_lock(folder / LOCK_FILE)
    with pytest.raises(OutputError, match="is being written by another run"):
        train_afresh_if_broken(spec, folder)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith("policy")] == ["policy"]
    holder.stdin.close()
