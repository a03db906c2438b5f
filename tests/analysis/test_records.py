"""The run records of results.json and the rollouts of eval.json are typed records with a
schema version: written and read back whole, another schema refused in one line."""

from __future__ import annotations

import dataclasses
import json
import logging

import pytest

from analysis.plan import RunConfig, plan_runs
from analysis.runs import RESULT_FILE, ConfigRecord, RunRecord, read_result
from analysis.settings import compare_settings
from pvp.errors import ConfigError, DatasetError
from pvp.evaluation.report import (
    EvalReport,
    EvalSettings,
    holds_other_evaluation,
    read_eval,
    rollout_from_json,
    rollout_json,
    write_eval,
)
from pvp.evaluation.rollout import RolloutConfig, RolloutRecord
from pvp.policy.config import ChunkExecution

ROLLOUTS = (
    RolloutRecord(0, 11, "green_plate", "slot_0", True, "slot_0", True, 21, 16, "", "placed"),
    RolloutRecord(1, 12, "blue_plate", "slot_3", False, "", False, 100, -1, "timeout", "late"),
)


def _planned_config() -> RunConfig:
    settings = compare_settings(preset="ci")
    files = {d.label: f"data/{d.label}.hdf5" for d in settings.datasets}
    return plan_runs(settings, "starts", files, lambda spec: "digest")[-1]


def _run_record() -> RunRecord:
    config = ConfigRecord.from_json(_planned_config().to_json())
    return RunRecord(
        "k" * 64, config, {"preset": "ci"}, (0, 1), (2,), ((2, 1.5),), ((2, 1.7),), {}, ROLLOUTS
    )


def test_a_run_record_reads_back_as_written_with_its_summary():
    record = _run_record()
    data = json.loads(json.dumps(record.to_json()))
    assert RunRecord.from_json(data) == record
    assert data["summary"]["successes"] == 1 and data["summary"]["rollouts"] == 2
    assert data["format"] == "pvp-workbench-run-record/1"


def test_a_run_records_config_is_typed_and_written_back_whole():
    planned = _planned_config()
    config = _run_record().config
    assert (config.arm, config.dataset) == (planned.arm, planned.dataset)
    assert (config.demos, config.seed) == (planned.demos, planned.seed)
    assert (config.head, config.steps) == (planned.network.head, planned.train.steps)
    assert (config.chunk, config.chunking) == (planned.network.chunk, planned.chunking.kind)
    assert config.to_json() == planned.to_json()
    written = json.loads(json.dumps(_run_record().to_json()))
    assert written["config"] == planned.to_json()


@pytest.mark.parametrize(
    "damage",
    [
        lambda c: c.pop("arm"),
        lambda c: c.update(demos="two"),
        lambda c: c["spec"].pop("network"),
        lambda c: c.update(chunking="ensemble"),
    ],
)
def test_a_run_record_with_a_damaged_config_is_refused_in_one_line(damage):
    data = json.loads(json.dumps(_run_record().to_json()))
    damage(data["config"])
    with pytest.raises(DatasetError, match="^a damaged run record") as info:
        RunRecord.from_json(data)
    assert "\n" not in str(info.value)


def test_a_run_record_of_another_schema_is_refused_in_one_line(tmp_path, caplog):
    data = _run_record().to_json() | {"format": "pvp-workbench-run-record/0"}
    with pytest.raises(DatasetError, match="format pvp-workbench-run-record/0; this version"):
        RunRecord.from_json(data)
    # In a run folder such a result is done again, with one line saying why.
    content = {"key": "k" * 64, "record": data, "train_seconds": 1.0, "eval_seconds": 1.0}
    (tmp_path / RESULT_FILE).write_text(json.dumps(content))
    with caplog.at_level(logging.WARNING, logger="analysis.runs"):
        assert read_result(tmp_path) is None
    assert "the run is done again" in caplog.text and len(caplog.records) == 1


def test_a_rollout_record_with_a_missing_or_unknown_field_is_refused():
    data = rollout_json(ROLLOUTS[0])
    assert rollout_from_json(data) == ROLLOUTS[0]
    for bad in ({k: v for k, v in data.items() if k != "failure"}, data | {"mode": "x"}):
        with pytest.raises(DatasetError, match="a rollout record must hold"):
            rollout_from_json(bad)


def test_a_rollout_record_with_an_unknown_failure_mode_is_refused_in_one_line():
    data = rollout_json(ROLLOUTS[1])
    with pytest.raises(DatasetError, match="unknown failure mode 'tilted over'"):
        rollout_from_json(data | {"failure": "tilted over"})
    with pytest.raises(ConfigError, match="unknown failure mode"):
        dataclasses.replace(ROLLOUTS[1], failure="late")


def test_a_rollout_record_names_a_failure_exactly_when_it_failed():
    with pytest.raises(DatasetError, match="names a failure exactly when it failed"):
        rollout_from_json(rollout_json(ROLLOUTS[1]) | {"success": True})
    with pytest.raises(ConfigError, match="names a failure exactly when it failed"):
        dataclasses.replace(ROLLOUTS[0], success=False)


def test_an_evaluation_reads_back_whole_and_another_format_is_one_line(tmp_path):
    settings = EvalSettings(2, "rack", 0, "sample", RolloutConfig(horizon=100), ChunkExecution())
    report = EvalReport("/runs/a", {"preset": "ci"}, settings, ROLLOUTS, 3.5)
    path = tmp_path / "eval.json"
    path.write_text(json.dumps(report.to_json()))
    assert read_eval(path) == report
    assert json.loads(path.read_text())["summary"]["success_rate"] == 0.5
    path.write_text(json.dumps(report.to_json() | {"format": "pvp-workbench-eval/1"}))
    with pytest.raises(DatasetError) as info:
        read_eval(path)
    assert "format pvp-workbench-eval/1; this version reads pvp-workbench-eval/2" in str(info.value)
    assert "\n" not in str(info.value)


def test_an_evaluation_is_overwritten_only_by_one_of_the_same_settings(tmp_path):
    settings = EvalSettings(2, "rack", 0, "sample", RolloutConfig(horizon=100), ChunkExecution())
    path = tmp_path / "eval.json"
    assert not holds_other_evaluation(path, settings)  # nothing there yet
    write_eval(path, EvalReport("/runs/a", {"preset": "ci"}, settings, ROLLOUTS, 3.5))
    assert read_eval(path).rollouts == ROLLOUTS
    assert not holds_other_evaluation(path, settings)
    assert holds_other_evaluation(path, dataclasses.replace(settings, seed=1))
    longer = dataclasses.replace(settings, rollout=RolloutConfig(horizon=120))
    assert holds_other_evaluation(path, longer)
    path.write_text(json.dumps(json.loads(path.read_text()) | {"format": "pvp-workbench-eval/1"}))
    assert holds_other_evaluation(path, settings)  # not one this version reads: kept
