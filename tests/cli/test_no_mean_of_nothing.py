"""A mean and spread of nothing is never printed as 0.00 +- 0.00."""

from __future__ import annotations

from pvp.collection.ablation import AblationRow, format_table
from pvp.evaluation.evaluate import summarize_rollouts
from pvp.evaluation.rollout import RolloutRecord
from pvp.outcomes import FailureMode
from workbench.cli.evaluate import success_steps_words


def _rollout(index: int, steps: int, failure: FailureMode | None) -> RolloutRecord:
    placed = failure is None
    return RolloutRecord(
        index, index, "green_plate", "slot_0", placed, "slot_0" if placed else "",
        placed, steps, steps - 5, failure, "" if placed else "fell",
    )  # fmt: skip


def test_eval_says_there_is_no_success_to_measure_rather_than_a_zero_mean() -> None:
    failed = summarize_rollouts([_rollout(0, 40, FailureMode.DROPPED)])
    assert success_steps_words(failed) == "no successes to measure steps on"
    placed = summarize_rollouts([_rollout(0, 40, None), _rollout(1, 44, None)])
    assert success_steps_words(placed).startswith("steps of successes 42.00 +- ")


def test_an_ablation_variant_without_episodes_shows_no_length() -> None:
    rows = [
        AblationRow("naive", 0, 3, 0, 0, 3, 0.0, 0.0, stopped="stopped after 3 failures"),
        AblationRow("ccg+tr", 2, 0, 0, 1, 2, 40.0, 2.0),
    ]
    table = format_table(rows)
    assert "0.00 +- 0.00" not in table
    assert "| - |" in table and "40.00 +- 2.00" in table
