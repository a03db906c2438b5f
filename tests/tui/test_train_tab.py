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
                "train-steps": "10",
                "train-rollouts": "1",
                "train-horizon": "2",
            },
        )
        await pilot.press("ctrl+r")
        await wait_for_job(pilot, "train")
        assert text_of(app, "#train .status").startswith("done: 2 policies")

        table = app.query_one("#train-results", DataTable)
        rows = [table.get_row_at(i) for i in range(table.row_count)]
        assert [r[:4] for r in rows] == [
            ["demos.hdf5", "1", "0", "10"],
            ["demos.hdf5", "2", "0", "10"],
        ]
        for n, row in zip((1, 2), rows, strict=True):
            report = json.loads((workdir / f"runs/demos-ci-gmm-n{n}-s0/eval.json").read_text())
            assert report["policy"]["demos"] == n and len(report["rollouts"]) == 1
            assert report["settings"]["rollout"] == {"dt": 0.2, "horizon": 2, "release_steps": 5}
            assert report["rollouts"][0]["steps"] <= 2
            assert row[5] == f"{report['summary']['successes']}/1"  # the table shows eval.json
        bar = app.query_one("#train-progress")
        assert bar.progress == bar.total  # the bar covered the whole sweep

    # A new session lists the same results, read back from the run folders.
    again = WorkbenchApp(workdir)
    async with again.run_test() as pilot:
        table = again.query_one("#train-results", DataTable)
        await wait_until(pilot, lambda: table.row_count == 2, "the earlier results")
        assert [table.get_row_at(i) for i in range(2)] == rows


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
        assert not (workdir / "runs").exists()
