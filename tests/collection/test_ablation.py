"""The robustness ablation's command: three variants, a table, the reasons, a chart."""

from __future__ import annotations

import cv2
import pytest

from pvp.collection.ablation import AblationRow, format_failures, format_table
from pvp.collection.result import CycleResult
from workbench.cli import main


def test_ablate_robustness_writes_table_reasons_and_chart(tmp_path, capsys) -> None:
    out = tmp_path / "abl"
    argv = ["ablate", "robustness", "--episodes", "1", "--variants", "naive,ccg+tr"]
    assert main([*argv, "--out", str(out)]) == 0
    text = (out / "robustness.md").read_text()
    for ablation in ("naive", "ccg+tr"):
        assert f"| {ablation} | 1 |" in text
    assert "| ccg |" not in text  # not asked for
    assert "## Interventions" in text
    chart = cv2.imread(str(out / "robustness.png"))
    assert chart is not None and chart.shape[2] == 3
    assert "wrote robustness.md" in capsys.readouterr().out


@pytest.mark.parametrize("variants", ["ccg,tr", "ccg,ccg", ""])
def test_bad_variants_are_refused_with_nothing_written(tmp_path, capsys, variants) -> None:
    out = tmp_path / "abl"
    argv = ["ablate", "robustness", "--episodes", "1", "--variants", variants]
    assert main([*argv, "--out", str(out)]) == 2
    assert "--variants must name some of naive, ccg, ccg+tr" in capsys.readouterr().err
    assert not out.exists()


def test_failure_list_names_each_intervention() -> None:
    result = CycleResult("intervention", "plate tilted 40 deg | from upright", 7, "red_plate")
    text = format_failures([("naive", result)])
    assert "| naive | 7 | red_plate | plate tilted 40 deg / from upright |" in text
    assert format_failures([]) == "No intervention was needed."
    row = AblationRow("ccg", 10, 0, 2, 0, 12, 30.0, 1.5)
    assert row.episodes_between_interventions == 10.0
    assert "| ccg | 10 | 0 | 10.0 | 2 | 0 | 30.00 +- 1.50 |" in format_table([row])
