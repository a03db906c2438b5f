"""Snapshots of every tab (F1 to F6) at 100x30, and of the Collect tab at 80x24.

The app runs on a working folder made here with fixed content: two small datasets and a
finished Train study. What would still differ between machines or runs is pinned before a
shot: the folder's path reads WORKDIR, the log's clock reads 12:00:00, the theme is the
default and the input cursor does not blink.

After a deliberate change of the screens: ``pytest tests/tui/test_snapshots.py
--snapshot-update``, then look at the new SVGs in ``__snapshots__`` before committing them.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from textual.pilot import Pilot
from textual.widgets import DataTable, Input

from analysis.results import RESULTS_FILE, results_bytes
from analysis.settings import sizes_settings
from tests.analysis.study_records import rollouts, run_record, study_results
from tests.policy.conftest import write_demos
from tests.tui.conftest import text_of, wait_until
from workbench.tui.app import TABS, WorkbenchApp
from workbench.tui.log_pane import LogPane
from workbench.tui.pane import WorkPane

SHOWN_WORKDIR = "WORKDIR"
SHOWN_TIME = "12:00:00"
STAMP = re.compile(r"^\d\d:\d\d:\d\d")


def _finished_train_study(out: Path, data: Path) -> None:
    """A results.json as a finished sizes study leaves it."""
    settings = sizes_settings(str(data), "pvp", "dishrack", False, (4, 8), 2, 4)
    runs = []
    for demos, successes in ((4, ((1, 0, 0, 1), (0, 0, 1, 0))), (8, ((1, 1, 0, 1), (1, 1, 1, 0)))):
        for seed, outcomes in enumerate(successes):
            runs.append(run_record("pvp", demos, seed, rollouts(outcomes)))
    out.mkdir(parents=True)
    (out / RESULTS_FILE).write_bytes(results_bytes(study_results(settings, runs)))


@pytest.fixture
def app(workdir: Path, monkeypatch: pytest.MonkeyPatch) -> WorkbenchApp:
    """The app on a fixed working folder, with what varies between runs pinned."""
    write_demos(workdir / "data" / "pvp.hdf5", [6, 5, 7, 6, 5, 6, 8])
    write_demos(
        workdir / "data" / "kin.hdf5", [4, 4, 9, 5], source="kinesthetic", placed=[1, 1, 0, 1]
    )
    _finished_train_study(workdir / "train", workdir / "data" / "pvp.hdf5")

    real = str(workdir.resolve())
    set_status = WorkPane.set_status
    show_line = LogPane.on_log_pane_line

    def pinned_status(pane: WorkPane, text: str) -> None:
        set_status(pane, text.replace(real, SHOWN_WORKDIR))

    def pinned_line(pane: LogPane, message: LogPane.Line) -> None:
        message.text = STAMP.sub(SHOWN_TIME, message.text.replace(real, SHOWN_WORKDIR), count=1)
        show_line(pane, message)

    monkeypatch.setattr(WorkPane, "set_status", pinned_status)
    monkeypatch.setattr(LogPane, "on_log_pane_line", pinned_line)
    monkeypatch.delenv("NO_COLOR", raising=False)  # the app would draw without colour
    return WorkbenchApp(workdir)


def settled(key: str):
    """A pilot step: show the tab on ``key`` once every tab has loaded what the folder holds."""

    async def run_before(pilot: Pilot) -> None:
        app = pilot.app
        app.theme = "textual-dark"  # TEXTUAL_THEME in the environment would change every colour
        await wait_until(pilot, lambda: app.query_one("#scene").objects != (), "the objects")
        train = lambda: text_of(app, "#train .status")  # noqa: E731
        await wait_until(pilot, lambda: train().startswith("report:"), "the stored study")
        await pilot.press(key)
        await pilot.pause()
        # Showing the Datasets tab rescans the folder on a worker: wait for every worker.
        await wait_until(pilot, lambda: all(w.is_finished for w in app.workers), "the workers")
        assert app.query_one("#datasets-table", DataTable).row_count == 2
        for field in app.query(Input):
            field.cursor_blink = False  # a blinking cursor is on or off by chance
        await pilot.pause()

    return run_before


@pytest.mark.parametrize("tab", TABS)
def test_every_tab_at_100x30(app: WorkbenchApp, snap_compare, tab: str) -> None:
    key = f"f{TABS.index(tab) + 1}"
    assert snap_compare(app, terminal_size=(100, 30), run_before=settled(key))


def test_the_collect_tab_at_80x24(app: WorkbenchApp, snap_compare) -> None:
    assert snap_compare(app, terminal_size=(80, 24), run_before=settled("f3"))
