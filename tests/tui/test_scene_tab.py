"""The Scene tab lists the chosen variant's objects and renders its preview files."""

from __future__ import annotations

import json
import re
from pathlib import Path

from textual.widgets import DataTable, Select

from tests.tui.conftest import drive, fill, text_of, wait_for_job, wait_until
from workbench.tui.app import WorkbenchApp


def _objects(app: WorkbenchApp) -> list[tuple[str, str]]:
    table = app.query_one("#scene-objects", DataTable)
    return [tuple(map(str, table.get_row_at(i)[:2])) for i in range(table.row_count)]


@drive
async def test_the_object_list_follows_the_task_and_the_preview_is_written(workdir: Path) -> None:
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()  # the first tab settles before any key
        await wait_until(pilot, lambda: len(_objects(app)) == 4, "the dish rack's plates")
        assert {c for _, c in _objects(app)} == {"plate"}
        app.query_one("#scene-task", Select).value = "table"
        await wait_until(pilot, lambda: ("bowl", "bowl") in _objects(app), "the table's objects")
        assert app.query_one("#scene-slots").disabled

        app.query_one("#scene-task", Select).value = "dishrack"
        fill(app, {"scene-out": "preview"})
        await wait_until(pilot, lambda: ("red_plate", "plate") in _objects(app), "the rack")
        app.query_one("#scene-plate", Select).value = "red_plate"
        await pilot.press("ctrl+r")
        await wait_for_job(pilot, "scene")
        overview = workdir / "preview" / "overview.png"
        assert text_of(app, "#scene .status").startswith("preview image:\npreview/overview.png")
        assert overview.stat().st_size > 0 and (workdir / "preview" / "wrist.png").exists()
        names = [o["name"] for o in json.loads((workdir / "preview/objects.json").read_text())]
        assert names == [name for name, _ in _objects(app)]


@drive
async def test_a_slot_count_that_does_not_parse_is_refused(workdir: Path) -> None:
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()  # the first tab settles before any key
        fill(app, {"scene-slots": "ten"})
        await pilot.press("ctrl+r")
        assert app.query_one("#scene").job is None
        assert "slots must be a whole number, got 'ten'" in text_of(app, "#scene .form-error")
        assert not (workdir / "scene_preview").exists()


@drive
async def test_listed_objects_are_drawn_whole_at_once(workdir: Path) -> None:
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        pane = app.query_one("#scene")
        await wait_until(pilot, lambda: len(pane.objects) == 4, "the dish rack's plates")
        table = app.query_one("#scene-objects", DataTable)
        table.clear(columns=True)
        table.add_columns("object", "category", "colour")  # a table as first mounted
        pane._show_objects(pane.objects)
        screen = app.export_screenshot().replace("&#160;", " ")  # drawn now, before idle
        for o in pane.objects:
            assert re.search(rf">\s*{o.name}\s*<", screen), f"{o.name} is cut off"


@drive
async def test_a_fault_while_listing_the_objects_is_shown_not_lost(workdir, monkeypatch) -> None:
    def broken(task, slots):
        raise RuntimeError("mesh missing")

    monkeypatch.setattr("workbench.tui.scene_tab.list_objects", broken)
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()
        message = "could not build the scene (RuntimeError: mesh missing)"
        await wait_until(
            pilot, lambda: message in text_of(app, "#scene .form-error"), "the fault's message"
        )
        assert _objects(app) == []
