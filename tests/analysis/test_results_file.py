"""results.json is written from typed records and read back into them in one place: the same
bytes after a read and a write, another format or a damaged file refused in one line."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest

from analysis.report import report_markdown
from analysis.results import (
    RESULTS_FILE,
    CorrectedRollout,
    CorrectionFile,
    StudyResults,
    load_results,
    read_results,
    results_bytes,
)
from analysis.settings import compare_settings, corrections_settings
from analysis.timing import TIMING_FILE, load_timing, timing_bytes
from pvp.errors import DatasetError
from tests.analysis.study_records import rollouts, run_record, study_results

# What ci-scale studies (compare, noise, corrections) wrote before their records were typed:
# results.json, report.md and timing.json.
STUDIES = Path(__file__).parent / "studies"


def _compare() -> StudyResults:
    settings = compare_settings(sizes=(2, 4), seeds=1, rollouts=3, preset="ci")
    runs = [
        run_record(arm.label, n, 0, rollouts([1, n == 4, 0]), arm.dataset)
        for arm in settings.arms
        for n in settings.sizes
    ]
    return study_results(settings, runs)


def _corrections() -> StudyResults:
    settings = corrections_settings(demos=2, corrections=2, seeds=1, rollouts=2, preset="ci")
    runs = [run_record("pvp", n, 0, rollouts([1, 0])) for n in (2, 4)]
    made = (CorrectedRollout(0, "green_plate", 12, "release out of place", True),)
    corrections = (CorrectionFile(0, "key", "corrections-a.hdf5", made, 1),)
    results = study_results(
        settings, [*runs, run_record("pvp + corrections", 4, 0, runs[0].rollouts)]
    )
    return StudyResults(
        results.settings, results.starts, results.datasets, results.runs, corrections
    )


@pytest.mark.parametrize("made", [_compare, _corrections])
def test_results_read_back_as_written_and_write_the_same_bytes(tmp_path, made):
    results = made()
    written = results_bytes(results)
    (tmp_path / RESULTS_FILE).write_bytes(written)
    back = read_results(tmp_path)
    assert back == results
    assert results_bytes(back) == written
    assert back.runs[0].rollouts[0].success is True and back.runs[0].config.arm == "pvp"


def test_only_the_corrections_study_holds_corrections_as_files_always_have():
    data = json.loads(results_bytes(_compare()))
    assert list(data) == ["format", "study", "settings", "starts", "datasets", "runs", "versions"]
    data = json.loads(results_bytes(_corrections()))
    assert list(data)[-2:] == ["corrections", "versions"]
    assert data["corrections"][0]["rollouts"][0]["trigger"] == "release out of place"


def test_results_of_another_format_are_one_line_and_not_read(tmp_path, caplog):
    data = _compare().to_json() | {"format": "pvp-workbench-study/1"}
    (tmp_path / RESULTS_FILE).write_text(json.dumps(data))
    with pytest.raises(DatasetError) as info:
        load_results(tmp_path / RESULTS_FILE)
    assert "format pvp-workbench-study/1; this version reads pvp-workbench-study/2" in str(
        info.value
    )
    with caplog.at_level(logging.WARNING, logger="analysis.results"):
        assert read_results(tmp_path) is None
    assert len(caplog.records) == 1 and "\n" not in caplog.text.strip()
    assert read_results(tmp_path / "nowhere") is None


def _damaged_rollout(data: dict) -> None:
    del data["runs"][1]["rollouts"][0]["steps"]


def _damaged_config(data: dict) -> None:
    del data["runs"][0]["config"]["arm"]


def _damaged_run_format(data: dict) -> None:
    data["runs"][0]["format"] = "pvp-workbench-run-record/0"


def _damaged_settings(data: dict) -> None:
    data["settings"]["sizes"] = [4, 2]


def _damaged_dataset(data: dict) -> None:
    data["datasets"][0]["lengths"] = ["ten"]


def _damaged_starts(data: dict) -> None:
    del data["starts"]["homes"]


def _damaged_study(data: dict) -> None:
    data["study"] = "noise"


@pytest.mark.parametrize(
    "damage, words",
    [
        (_damaged_rollout, "a rollout record must hold"),
        (_damaged_config, "a damaged run record (KeyError: 'arm')"),
        (_damaged_run_format, "a run record of format pvp-workbench-run-record/0"),
        (_damaged_settings, "--sizes must go from small to large"),
        (_damaged_dataset, "is damaged (ValueError"),
        (_damaged_starts, "is damaged (KeyError: 'homes')"),
        (_damaged_study, "study 'noise' with the settings of 'compare'"),
    ],
)
def test_a_damaged_results_file_is_refused_in_one_line_naming_it(tmp_path, damage, words):
    data = _compare().to_json()
    damage(data)
    path = tmp_path / RESULTS_FILE
    path.write_text(json.dumps(data))
    with pytest.raises(DatasetError) as info:
        load_results(path)
    message = str(info.value)
    assert message.startswith(str(path)) and words in message and "\n" not in message


@pytest.mark.parametrize("study", ["compare", "noise", "corrections"])
def test_a_results_file_written_before_reads_back_and_writes_the_same_bytes(study):
    path = STUDIES / study / RESULTS_FILE
    results = load_results(path)
    assert results.study == study and results.runs and results.datasets
    assert results_bytes(results) == path.read_bytes()


@pytest.mark.parametrize("study", ["compare", "noise", "corrections"])
def test_the_report_of_a_results_file_written_before_is_the_same_report(study):
    results = load_results(STUDIES / study / RESULTS_FILE)
    timing = load_timing(STUDIES / study / TIMING_FILE)
    assert report_markdown(results, timing) == (STUDIES / study / "report.md").read_text()


@pytest.mark.parametrize("study", ["compare", "noise", "corrections"])
def test_a_stored_timing_file_reads_back_as_the_bytes_it_was(study):
    path = STUDIES / study / TIMING_FILE
    timing = load_timing(path)
    assert timing.workers >= 1 and timing.seconds.total >= timing.seconds.runs
    assert timing_bytes(timing) == path.read_bytes()


@pytest.mark.parametrize(
    "damage",
    [
        lambda d: d.pop("seconds"),
        lambda d: d["seconds"].pop("total"),
        lambda d: d["seconds"].update(extra=1.0),
        lambda d: d.update(workers="two"),
    ],
)
def test_a_damaged_timing_file_is_one_line_naming_it(tmp_path: Path, damage):
    data = json.loads((STUDIES / "compare" / TIMING_FILE).read_text())
    damage(data)
    path = tmp_path / TIMING_FILE
    path.write_text(json.dumps(data))
    with pytest.raises(DatasetError, match=f"{path} is damaged") as info:
        load_timing(path)
    assert "\n" not in str(info.value)
