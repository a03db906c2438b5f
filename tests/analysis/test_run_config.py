"""One run config from the study's plan to the checkpoint: the planned spec is what the worker
trains and what policy.json keeps, with one digest of the demos."""

from __future__ import annotations

import pytest

from analysis.plan import plan_runs
from analysis.settings import sizes_settings
from pvp.errors import DatasetError
from pvp.policy.train import demos_digest, train_policy
from tests.policy.conftest import write_demos


def _one_run(data):
    settings = sizes_settings(str(data), "pvp", "dishrack", False, (3,), 1, 1, preset="ci")
    files = {settings.datasets[0].label: str(data)}
    (run,) = plan_runs(settings, "starts", files, demos_digest)
    return run


def test_the_planned_spec_is_the_checkpoints_spec(tmp_path):
    data = write_demos(tmp_path / "d.hdf5", [6, 5, 7, 6, 5, 6, 5, 6])
    run = _one_run(data)
    meta = train_policy(run.spec, tmp_path / "run", device="cpu").meta
    assert meta.spec == run.spec
    assert meta.spec.demos_sha256 == run.spec.demos_sha256 == meta.data[0].sha256
    # The digest covers every demo the run reads: its training and validation demos.
    assert len(meta.data[0].selection.val) == run.train.val_demos


def test_a_run_whose_demos_changed_since_it_was_planned_is_refused(tmp_path):
    data = write_demos(tmp_path / "d.hdf5", [6, 5, 7, 6, 5, 6, 5, 6])
    run = _one_run(data)
    data.unlink()
    write_demos(data, [6, 5, 7, 6, 5, 6, 5, 6], seed=1)
    with pytest.raises(DatasetError, match="not the ones this run was planned on"):
        train_policy(run.spec, tmp_path / "run", device="cpu")
    assert not (tmp_path / "run").exists()
