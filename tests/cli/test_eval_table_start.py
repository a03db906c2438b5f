"""``pvp-workbench eval --start table``: rollouts from the plate stand, recorded apart from
rack starts; refused, with nothing written, for a policy of the table task."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pvp.dataset import DatasetMeta, DatasetWriter, EpisodeData
from pvp.policy.train import train_policy
from tests.policy.test_train import ci_spec
from workbench.cli import main


def _tiny_run(folder: Path, task: str) -> Path:
    """A two-step policy on three short random demos of ``task``."""
    rng = np.random.default_rng(0)
    data = folder / f"{task}.hdf5"
    writer = DatasetWriter(data, DatasetMeta("pvp", "none", task, False, 0, {"test": True}))
    for _ in range(3):
        obs = {
            "wrist_rgb": rng.integers(0, 255, (6, 128, 128, 3), dtype=np.uint8),
            "ee_pose": np.tile([0.4, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], (6, 1)),
            "gripper": np.ones((6, 1)),
        }
        actions = rng.normal(0.0, 0.01, (6, 7))
        writer.add_episode(EpisodeData(actions, np.zeros((6, 5)), obs, {"placed": True}))
    run = folder / f"run_{task}"
    train_policy(ci_spec(data, 2, steps=2), run, device="cpu")
    return run


def test_table_starts_are_evaluated_and_written_beside_the_rack_results(tmp_path):
    run = _tiny_run(tmp_path, "dishrack")
    argv = ["eval", "--ckpt", str(run), "--rollouts", "1", "--start", "table", "--horizon", "2"]
    assert main(argv) == 0
    result = json.loads((run / "eval_table.json").read_text())
    assert result["settings"]["start"] == "table"
    (rollout,) = result["rollouts"]
    assert rollout["home"] == "table" and rollout["own_target"] is False
    assert not (run / "eval.json").exists()  # rack results keep their own file


def test_a_table_task_policy_is_refused_a_table_start(tmp_path, capsys):
    run = _tiny_run(tmp_path, "table")
    before = sorted(p.name for p in run.iterdir())
    assert main(["eval", "--ckpt", str(run), "--rollouts", "1", "--start", "table"]) == 2
    err = capsys.readouterr().err.strip()
    assert "needs a dishrack policy" in err and "\n" not in err
    assert sorted(p.name for p in run.iterdir()) == before


def test_eval_help_explains_the_table_start(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--start {rack,table}" in text and "plate stand on the table" in text
