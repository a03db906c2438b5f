"""The Train and Compare tabs' results rows: the seeds' spread and the cell's Wilson interval,
in a table that fits beside the form at 80x24."""

from __future__ import annotations

from pathlib import Path

import pytest
from textual.widgets import DataTable

from analysis.results import RESULTS_FILE, results_bytes
from analysis.settings import StudySettings, compare_settings, sizes_settings
from analysis.stats import Cell, wilson
from tests.analysis.study_records import rollouts, run_record, study_results
from tests.tui.conftest import drive, wait_until
from workbench.tui.app import WorkbenchApp
from workbench.tui.study_pane import RESULT_COLUMNS, result_rows


def test_a_row_shows_the_seeds_spread_and_the_wilson_interval_of_every_rollout():
    cell = Cell("pvp", 32, (0.8, 0.6), 7, 5, 10)
    [(key, row)] = result_rows([cell])
    shown = dict(zip(RESULT_COLUMNS, row, strict=True))
    assert key == "pvp/32"
    assert (shown["data"], shown["N"]) == ("pvp", "32")
    assert shown["%±sd"] == "70±10" and shown["placed"] == "7/10"
    # 7 of 10: Wilson 39.7 % to 89.2 %.
    w = wilson(7, 10)
    assert shown["95% CI"] == f"{100 * w.low:.0f}-{100 * w.high:.0f}" == "40-89"


def test_no_placement_still_has_an_interval_above_zero():
    [(_, row)] = result_rows([Cell("kinesthetic", 8, (0.0,), 0, 0, 8)])
    assert row[-1] == "0-32"  # Wilson for 0 of 8 reaches 32.4 %


def _write_results(out: Path, settings: StudySettings) -> int:
    """A finished study's results.json: every seed's policy places a different share of its
    rollouts. Returns how many rows the table will have."""
    runs = []
    for arm in settings.arms:
        for demos in settings.sizes:
            for seed in range(settings.seeds):
                placed = [(i + seed) % 4 != 0 for i in range(settings.rollouts)]
                runs.append(run_record(arm.label, demos, seed, rollouts(placed), arm.dataset))
    out.mkdir(parents=True)
    (out / RESULTS_FILE).write_bytes(results_bytes(study_results(settings, runs)))
    return len(settings.arms) * len(settings.sizes)


@pytest.mark.parametrize("tab", ["train", "compare"])
@drive
async def test_the_results_table_fits_beside_the_form_at_80x24(workdir: Path, tab: str) -> None:
    # The paper's scale, with a three-digit size: 3 seeds of 50 rollouts, so 150 per cell.
    if tab == "train":
        data = str(workdir / "pvp.hdf5")
        settings = sizes_settings(data, "pvp", "dishrack", False, (8, 32, 128), 3, 50)
        out = workdir / "train"
    else:
        settings = compare_settings(sizes=(8, 32, 128), seeds=3, rollouts=50)
        out = workdir / "report"
    rows = _write_results(out, settings)
    app = WorkbenchApp(workdir)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()  # the first tab settles before any key
        await pilot.press("f5" if tab == "train" else "f6")
        table = app.query_one(f"#{tab}-results", DataTable)
        await wait_until(pilot, lambda: table.row_count == rows, "the stored results")
        await pilot.pause()
        assert table.virtual_size.width <= table.scrollable_content_region.width
        assert app.screen.region.contains_region(table.region)
        shown = [table.get_row_at(i) for i in range(rows)]
        # Every arm's name shows whole, and every cell's numbers.
        assert {row[0] for row in shown} == {arm.label for arm in settings.arms}
        assert all("/150" in row[3] for row in shown)
