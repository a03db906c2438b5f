"""The Train tab trains and evaluates per size and seed; bad sizes are refused in the form."""

from __future__ import annotations

import json
from pathlib import Path

from textual.widgets import DataTable, Select

from tests.policy.conftest import write_demos
from tests.tui.conftest import drive, fill, text_of, wait_for_job, wait_until
from workbench.tui.app import WorkbenchApp


@drive
async def test_a_sweep_trains_evaluates_and_tabulates_every_run(workdir: Path) -> None:
    write_demos(workdir / "demos.hdf5", [6, 5, 7, 6, 5, 6, 6])
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()  # the first tab settles before any key
        await pilot.press("f5")
        app.query_one("#train-preset", Select).value = "ci"
        fill(
            app,
            {
                "train-data": "demos.hdf5",
                "train-sizes": "1,2",
                "train-rollouts": "1",
                "train-horizon": "2",
                "train-workers": "1",
            },
        )
        await pilot.press("ctrl+r")
        await wait_for_job(pilot, "train")
        assert text_of(app, "#train .status").startswith("report: train/report.md (2 policies")

        table = app.query_one("#train-results", DataTable)
        rows = [table.get_row_at(i) for i in range(table.row_count)]
        assert [r[:2] for r in rows] == [["demos", "1"], ["demos", "2"]]
        results = json.loads((workdir / "train/results.json").read_text())
        assert results["study"] == "sizes"
        assert results["datasets"][0]["file"] == str(workdir / "demos.hdf5")
        for row, run in zip(rows, results["runs"], strict=True):
            assert run["config"]["demos"] == int(row[1]) and len(run["rollouts"]) == 1
            assert run["config"]["rollout"]["horizon"] == 2
            assert row[3] == f"{run['summary']['successes']}/1"  # the table shows the records
        bar = app.query_one("#train-progress")
        assert bar.progress == bar.total  # the bar covered the whole sweep

    # A new session lists the same results, read back from the output folder.
    again = WorkbenchApp(workdir)
    async with again.run_test() as pilot:
        table = again.query_one("#train-results", DataTable)
        await wait_until(pilot, lambda: table.row_count == 2, "the earlier results")
        assert [table.get_row_at(i) for i in range(2)] == rows
        assert "(finished earlier)" in text_of(again, "#train .status")
        assert again.query_one("#train-progress").percentage == 1.0


@drive
async def test_sizes_that_do_not_parse_are_refused_in_the_form(workdir: Path) -> None:
    write_demos(workdir / "demos.hdf5", [6, 5])
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()  # the first tab settles before any key
        await pilot.press("f5")
        fill(app, {"train-data": "demos.hdf5", "train-sizes": "8,abc"})
        await pilot.press("ctrl+r")
        assert app.query_one("#train").job is None
        assert "'abc' is not a positive integer" in text_of(app, "#train .form-error")
        assert app.focused.id == "train-sizes"
        fill(app, {"train-sizes": "2,3"})
        await pilot.press("ctrl+r")
        assert "size 3 is more than demos.hdf5 holds (2 placed demos)" in text_of(
            app, "#train .form-error"
        )
        fill(app, {"train-sizes": "8", "train-data": "missing.hdf5"})
        await pilot.press("ctrl+r")
        assert "collect or teach one first" in text_of(app, "#train .form-error")
        assert not (workdir / "train").exists()
