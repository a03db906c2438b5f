"""The Compare tab runs the study from its form: live results, a cancel that keeps what
finished, the report's path at the end, and bad input refused in the form."""

from __future__ import annotations

import asyncio
import json
import multiprocessing
from pathlib import Path

from textual.widgets import DataTable, Select

from tests.policy.conftest import write_demos
from tests.tui.conftest import GUARD_SECONDS, drive, fill, text_of, wait_for_job, wait_until
from workbench.tui.app import WorkbenchApp

DEMOS = [6, 5, 7, 6, 5, 6]


def _given(workdir: Path) -> None:
    write_demos(workdir / "pvp.hdf5", DEMOS)
    write_demos(workdir / "kin.hdf5", DEMOS, seed=1, source="kinesthetic")


def _tiny(app: WorkbenchApp, sizes: str) -> None:
    app.query_one("#compare-preset", Select).value = "ci"
    fill(
        app,
        {
            "compare-sizes": sizes,
            "compare-seeds": "1",
            "compare-rollouts": "1",
            "compare-pvp": "pvp.hdf5",
            "compare-kin": "kin.hdf5",
            "compare-horizon": "2",
            "compare-workers": "1",
        },
    )


def _rows(app: WorkbenchApp) -> list[list]:
    table = app.query_one("#compare-results", DataTable)
    return [table.get_row_at(i) for i in range(table.row_count)]


@drive
async def test_a_cancelled_comparison_keeps_its_runs_and_a_rerun_finishes_the_report(
    workdir: Path,
) -> None:
    _given(workdir)
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()  # the first tab settles before any key
        await pilot.press("f6")
        pane = app.query_one("#compare")
        _tiny(app, "1,2")
        await pilot.press("ctrl+r")
        assert pane.job is not None, text_of(app, "#compare .status")
        # The table fills as runs finish, before the study ends.
        await wait_until(pilot, lambda: _rows(app) or pane.job is None, "a first finished run")
        assert pane.job is not None, "the study ended before it could be cancelled"
        await pilot.press("escape")
        await wait_for_job(pilot, "compare")
        status = text_of(app, "#compare .status")
        assert status.startswith("cancelled: ") and "ctrl+r continues" in status
        kept = int(status.split()[1])
        assert 1 <= kept < 4 and len(_rows(app)) >= 1
        assert not (workdir / "report/report.md").exists()  # written only by a finished study
        assert pane.available("compare") and not pane.available("cancel")

        await pilot.press("ctrl+r")  # the same settings continue the study
        await wait_for_job(pilot, "compare")
        assert text_of(app, "#compare .status").startswith("report: report/report.md (4 policies")
        assert [r[:2] for r in _rows(app)] == [
            ["pvp", "1"],
            ["pvp", "2"],
            ["kinesthetic", "1"],
            ["kinesthetic", "2"],
        ]
        timing = json.loads((workdir / "report/timing.json").read_text())
        assert timing["cached_runs"] >= kept  # what the cancel kept was not trained again
        results = json.loads((workdir / "report/results.json").read_text())
        placed = {
            (r["config"]["arm"], r["config"]["demos"]): r["summary"]["successes"]
            for r in results["runs"]
        }
        for row in _rows(app):
            assert row[3] == f"{placed[(row[0], int(row[1]))]}/1"  # the table shows the records
        assert set(pane.drawn) == {"pvp", "kinesthetic"}  # one line per arm in the chart
        bar = app.query_one("#compare-progress")
        assert bar.progress == bar.total


@drive
async def test_quitting_mid_study_ends_its_workers_and_writes_no_report(workdir: Path) -> None:
    _given(workdir)
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()  # the first tab settles before any key
        await pilot.press("f6")
        pane = app.query_one("#compare")
        _tiny(app, "1,2")
        await pilot.press("ctrl+r")
        # Quit while a worker process trains.
        await wait_until(pilot, lambda: "runs (" in text_of(app, "#compare .status"), "runs")
        assert multiprocessing.active_children()
        job, worker = pane.job, pane.worker
        await pilot.press("ctrl+q")
        await pilot.press("y")
        loop = asyncio.get_running_loop()
        deadline = loop.time() + GUARD_SECONDS
        while app.is_running and loop.time() < deadline:
            await asyncio.sleep(0.05)
        assert not app.is_running
    assert job is not None and job.cancelled and worker.is_finished
    assert not multiprocessing.active_children()
    assert (workdir / "report/study.json").exists()
    assert not (workdir / "report/report.md").exists()


@drive
async def test_bad_input_is_refused_in_the_form(workdir: Path) -> None:
    _given(workdir)
    (workdir / "taken").write_text("a file")
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()  # the first tab settles before any key
        await pilot.press("f6")
        pane = app.query_one("#compare")
        cases = [
            ({"compare-sizes": "2,abc"}, "compare-sizes", "'abc' is not a positive integer"),
            ({"compare-seeds": "-1"}, "compare-seeds", "seeds must be a positive integer"),
            ({"compare-rollouts": "0"}, "compare-rollouts", "rollouts must be a positive"),
            ({"compare-pvp": "none.hdf5"}, "compare-pvp", "collect or teach one first"),
            ({"compare-pvp": "kin.hdf5"}, "compare-pvp", "holds kinesthetic demos, not pvp"),
            ({"compare-sizes": "9"}, "compare-pvp", "size 9 is more than pvp.hdf5 holds"),
            ({"compare-out": "taken"}, "compare-out", "taken is a file; give a folder"),
        ]
        for values, field, message in cases:
            _tiny(app, "1")
            fill(app, {"compare-out": "report", **values})
            await pilot.press("ctrl+r")
            await pilot.pause()
            assert pane.job is None, values
            assert message in text_of(app, "#compare .form-error"), values
            assert app.focused.id == field, values
        assert not (workdir / "report").exists()
