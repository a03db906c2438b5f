"""Failure modes are one enumeration: the judge sets them, records carry them, files hold
their words, and summaries count them in the enumeration's order."""

from __future__ import annotations

import dataclasses
import json

import pytest

from analysis.stats import failure_counts
from pvp.errors import ConfigError, DatasetError
from pvp.evaluation.evaluate import summarize_rollouts
from pvp.evaluation.report import rollout_from_json, rollout_json, summary_json
from pvp.evaluation.rollout import RolloutRecord
from pvp.outcomes import TRUNCATING, FailureMode, failure_mode

PLACED = RolloutRecord(0, 1, "green_plate", "slot_0", True, "slot_0", True, 20, 15, None, "")
TILTED = RolloutRecord(
    1, 2, "blue_plate", "slot_3", False, "", False, 30, 25, FailureMode.WRONG_ANGLE, "tilted"
)

# The words eval.json and results.json already hold: a renamed value would orphan them.
STORED_WORDS = (
    "wrong angle",
    "misplaced",
    "not resting",
    "slot taken",
    "gripper never opened",
    "dropped",
    "early release",
    "timeout",
    "physics failure",
)


def test_the_modes_keep_the_words_and_order_files_and_tables_use():
    assert tuple(FailureMode) == STORED_WORDS
    assert [f"{mode}" for mode in FailureMode] == list(STORED_WORDS)
    assert {FailureMode.TIMEOUT, FailureMode.GRIPPER_NEVER_OPENED} == TRUNCATING


def test_a_stored_word_reads_as_its_mode_and_an_unknown_one_is_one_line():
    assert failure_mode("") is None and failure_mode(None) is None
    assert failure_mode("early release") is FailureMode.EARLY_RELEASE
    with pytest.raises(ConfigError) as info:
        failure_mode("fell over")
    assert str(info.value).count("\n") == 0
    assert "unknown failure mode 'fell over': valid are wrong angle, misplaced" in str(info.value)


def test_a_record_carries_the_mode_and_json_holds_the_same_words_as_before():
    assert PLACED.failure is None and TILTED.failure is FailureMode.WRONG_ANGLE
    placed, tilted = rollout_json(PLACED), rollout_json(TILTED)
    assert placed["failure"] == "" and type(placed["failure"]) is str
    assert json.loads(json.dumps(tilted))["failure"] == "wrong angle"
    assert rollout_from_json(json.loads(json.dumps(placed))) == PLACED
    back = rollout_from_json(json.loads(json.dumps(tilted)))
    assert back == TILTED and back.failure is FailureMode.WRONG_ANGLE


def test_a_record_given_a_stored_word_holds_its_mode():
    record = dataclasses.replace(TILTED, failure="dropped")
    assert record.failure is FailureMode.DROPPED
    assert dataclasses.replace(PLACED, failure="").failure is None
    with pytest.raises(DatasetError, match="unknown failure mode 'tilted'"):
        rollout_from_json(rollout_json(TILTED) | {"failure": "tilted"})  # the judge's old word


def test_summaries_count_every_mode_in_order_and_print_the_words():
    dropped = dataclasses.replace(TILTED, index=2, failure=FailureMode.DROPPED)
    summary = summarize_rollouts([PLACED, TILTED, dropped])
    assert list(summary.failures) == list(FailureMode)
    assert summary.failures[FailureMode.WRONG_ANGLE] == 1
    assert summary.failures[FailureMode.DROPPED] == 1 and sum(summary.failures.values()) == 2
    modes = ", ".join(f"{k} {v}" for k, v in summary.failures.items() if v)
    assert modes == "wrong angle 1, dropped 1"
    written = json.loads(json.dumps(summary_json(summary)))["failures"]
    assert list(written) == list(STORED_WORDS) and written["wrong angle"] == 1


def test_statistics_count_the_records_read_back_from_results_json_by_mode():
    rows = json.loads(json.dumps([rollout_json(r) for r in (PLACED, TILTED, TILTED)]))
    counts = failure_counts([rollout_from_json(row) for row in rows])
    assert list(counts) == list(FailureMode)
    assert counts[FailureMode.WRONG_ANGLE] == 2 and sum(counts.values()) == 2
