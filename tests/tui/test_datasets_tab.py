"""The Datasets tab finds every dataset under the working folder and draws its lengths."""

from __future__ import annotations

from pathlib import Path

import h5py
from textual.widgets import DataTable
from textual_plotext import PlotextPlot

from tests.policy.conftest import write_demos
from tests.tui.conftest import drive, text_of, wait_until
from workbench.tui.app import WorkbenchApp
from workbench.tui.datasets_work import find_dataset_files, scan


def _make_tree(root: Path) -> None:
    (root / "a" / "b").mkdir(parents=True)
    write_demos(root / "a" / "b" / "deep.hdf5", [6, 5, 7])
    write_demos(root / "top.hdf5", [4, 4, 9, 5], source="kinesthetic", placed=[1, 1, 0, 1])
    (root / ".hidden").mkdir()
    write_demos(root / ".hidden" / "skipped.hdf5", [3])
    with h5py.File(root / "other.h5", "w") as f:
        f["x"] = [1, 2, 3]


def test_the_scan_is_recursive_skips_hidden_folders_and_other_files(tmp_path: Path) -> None:
    _make_tree(tmp_path)
    assert [p.relative_to(tmp_path).as_posix() for p in find_dataset_files(tmp_path)] == [
        "a/b/deep.hdf5",
        "other.h5",
        "top.hdf5",
    ]
    rows = {r.path.name: r for r in scan(tmp_path)}
    assert set(rows) == {"deep.hdf5", "top.hdf5"}  # other.h5 is not a dataset
    top = rows["top.hdf5"]
    assert (top.episodes, top.unplaced, top.lengths) == (4, 1, (4, 4, 5))  # placed demos only


@drive
async def test_the_table_lists_them_and_the_histogram_follows_the_cursor(tmp_path: Path) -> None:
    _make_tree(tmp_path)
    app = WorkbenchApp(tmp_path)
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.pause()  # the first tab settles before any key
        await pilot.press("f4")
        table = app.query_one("#datasets-table", DataTable)
        await wait_until(pilot, lambda: table.row_count == 2, "the listing")
        assert [table.get_row_at(i)[:4] for i in range(2)] == [
            ["a/b/deep.hdf5", "pvp", "none", "3"],
            ["top.hdf5", "kinesthetic", "simulated", "4 (1 unpl.)"],
        ]
        pane = app.query_one("#datasets")
        plot = app.query_one("#datasets-histogram", PlotextPlot)
        assert pane.drawn.path.name == "deep.hdf5"  # the first row is highlighted
        await pilot.press("down")
        assert pane.drawn.path.name == "top.hdf5"
        assert "top.hdf5: lengths of 3 placed demos" in plot.plt.build()
        # A rescan keeps the cursor where it was, and the histogram with it.
        await pilot.press("ctrl+r")
        await wait_until(pilot, lambda: "2 datasets" in text_of(app, "#datasets .status"), "scan")
        await pilot.pause()
        assert table.cursor_row == 1 and pane.drawn.path.name == "top.hdf5"


@drive
async def test_at_80x24_every_column_shows_whole_and_a_long_path_keeps_its_name(
    tmp_path: Path,
) -> None:
    data = tmp_path / "studies" / "quick_seed7" / "data"
    data.mkdir(parents=True)
    write_demos(data / "kinesthetic.hdf5", [40] * 6, source="kinesthetic", placed=[1] * 5 + [0])
    write_demos(data / "pvp.hdf5", [30] * 6)
    app = WorkbenchApp(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        await pilot.press("f4")
        table = app.query_one("#datasets-table", DataTable)
        await wait_until(pilot, lambda: table.row_count == 2, "the listing")
        await pilot.pause(0.2)
        columns = list(table.columns.values())
        drawn = sum(c.get_render_width(table) for c in columns)
        assert drawn <= table.scrollable_content_region.width
        assert all(c.width >= len(c.label.plain) for c in columns)
        assert table.get_row_at(1)[0].endswith("data/pvp.hdf5")
        assert table.get_row_at(0)[3] == "6 (1 unpl.)"  # the others whole


@drive
async def test_ctrl_r_reaches_the_tab_on_show_when_nothing_has_the_focus(tmp_path: Path) -> None:
    app = WorkbenchApp(tmp_path)
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.pause()
        await pilot.press("f4")
        pane = app.query_one("#datasets")
        await wait_until(
            pilot, lambda: "0 datasets under" in text_of(app, "#datasets .status"), "a scan"
        )
        write_demos(tmp_path / "new.hdf5", [4, 5])
        app.set_focus(None)  # as after a click on the tab bar, or a field being disabled
        await pilot.press("ctrl+r")
        table = app.query_one("#datasets-table", DataTable)
        await wait_until(pilot, lambda: table.row_count == 1, "the rescan")
        assert app.focused is not None and pane in app.focused.ancestors
