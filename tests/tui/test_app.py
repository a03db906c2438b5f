"""The app as a whole: quitting with work running, the 80x24 layout, keys, palette, log."""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path

import pytest
from textual.widgets import Footer, TabbedContent

from pvp.dataset import open_dataset
from tests.tui.conftest import GUARD_SECONDS, drive, fill, wait_until
from workbench.tui.app import TABS, WorkbenchApp
from workbench.tui.confirm import ConfirmQuit
from workbench.tui.log_pane import LogPane

MAIN_ACTION = {
    "scene": "Render preview",
    "teach": "Start view",
    "collect": "Collect",
    "datasets": "Refresh",
    "train": "Train and evaluate",
    "compare": "Compare",
}


@drive
async def test_quitting_with_a_collection_running_asks_then_stops_it_cleanly(
    workdir: Path,
) -> None:
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()  # the first tab settles before any key
        pane = app.query_one("#collect")
        await pilot.press("f3")
        fill(app, {"collect-episodes": "40"})
        await pilot.press("ctrl+r")
        await wait_until(pilot, lambda: app.query_one("#collect-progress").progress >= 1, "work")
        await pilot.press("ctrl+q")
        assert isinstance(app.screen, ConfirmQuit)
        await pilot.press("n")  # keep working
        assert not isinstance(app.screen, ConfirmQuit) and app.is_running
        job, worker = pane.job, pane.worker
        assert job is not None and not job.cancelled

        await pilot.press("ctrl+q")
        await pilot.press("y")
        loop = asyncio.get_running_loop()
        deadline = loop.time() + GUARD_SECONDS
        while app.is_running and loop.time() < deadline:
            await asyncio.sleep(0.05)
        assert not app.is_running
    assert job.cancelled and worker.is_finished
    kept = open_dataset(workdir / "data/pvp.hdf5").num_episodes  # a valid file
    assert 1 <= kept < 40


@pytest.mark.parametrize("size", [(80, 24), (100, 30)])
@drive
async def test_every_tab_fits_the_terminal_with_its_keys_in_the_footer(
    workdir: Path, size: tuple[int, int]
) -> None:
    app = WorkbenchApp(workdir)
    async with app.run_test(size=size) as pilot:
        await pilot.pause()  # the first tab settles before any key
        screen = app.screen.region
        footer = app.query_one(Footer).region
        log = app.query_one(LogPane).region
        tab_labels = app.query_one(TabbedContent).query("Tab")
        assert all(screen.contains_region(t.region) for t in tab_labels)  # every tab shows
        for i, tab in enumerate(TABS, start=1):
            await pilot.press(f"f{i}")
            assert app.query_one(TabbedContent).active == tab
            pane = app.query_one(f"#{tab}")
            assert app.focused is not None and pane in app.focused.ancestors
            for widget in pane.query("Input, Select, Checkbox, DataTable, PlotextPlot"):
                region = widget.region
                assert region.area > 0, f"{widget} is not shown at {size}"
                assert screen.contains_region(region), f"{widget} is cut off at {size}"
                assert not region.overlaps(footer) and not region.overlaps(log), widget
            for row in pane.query(".field-row"):
                assert row.region.width >= 30 and row.region.height == 1
            keys = {b.binding.description for b in app.screen.active_bindings.values()}
            assert {MAIN_ACTION[tab], "Quit", "Log"} <= keys


@drive
async def test_a_key_after_switching_tabs_goes_to_the_new_tab(workdir: Path) -> None:
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()  # the first tab settles before any key
        fill(app, {"collect-episodes": "0"})
        await pilot.pause()
        # From the Scene tab straight to Collect, both keys queued at once: Collect's ctrl+r,
        # not Scene's, answers.
        app.simulate_key("f3")
        app.simulate_key("ctrl+r")
        await pilot.pause()
        assert app.query_one("#scene").job is None
        assert "episodes must be" in str(app.query_one("#collect .form-error").render())


@drive
async def test_every_tab_action_is_in_the_command_palette_and_runs_from_it(
    workdir: Path,
) -> None:
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()  # the first tab settles before any key
        commands = {c.title: c for c in app.get_system_commands(app.screen)}
        for tab, action in MAIN_ACTION.items():
            name = app.query_one(f"#{tab}").tab_name
            assert f"{name}: {action} (ctrl+r)" in commands
            assert any(t.startswith(f"Go to {name}") for t in commands)
        assert "Teach: Simulated teacher (ctrl+t)" in commands
        assert not any("Cancel" in t for t in commands)  # nothing runs, nothing to cancel

        commands["Train: Train and evaluate (ctrl+r)"].callback()  # no data yet: refused
        error = app.query_one("#train .form-error")
        await wait_until(pilot, lambda: "collect or teach" in str(error.render()), "a refusal")
        assert app.query_one(TabbedContent).active == "train"


@drive
async def test_the_log_pane_shows_library_logs_and_hides_on_its_key(workdir: Path) -> None:
    root = logging.getLogger()
    before = list(root.handlers)
    app = WorkbenchApp(workdir)
    async with app.run_test() as pilot:
        await pilot.pause()  # the first tab settles before any key
        pane = app.query_one(LogPane)
        logging.getLogger("pvp.collection").info("hello from the library")
        await wait_until(pilot, lambda: any("hello from" in s.text for s in pane.lines), "log")
        await pilot.press("ctrl+l")
        assert not pane.display
        await pilot.press("ctrl+l")
        assert pane.display
    assert root.handlers == before  # the terminal's handlers are back after the app


@drive
async def test_the_log_maximizes_from_the_palette_and_comes_back(workdir: Path) -> None:
    app = WorkbenchApp(workdir)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        pane = app.query_one(LogPane)
        normal = pane.region.height
        commands = {c.title: c for c in app.get_system_commands(app.screen)}
        commands["Log: maximize"].callback()
        await pilot.pause()
        assert app.screen.maximized is pane and pane.display
        assert pane.region.height >= 20  # the whole screen but the footer
        commands = {c.title: c for c in app.get_system_commands(app.screen)}
        assert "Log: maximize" not in commands
        commands["Minimize"].callback()
        await pilot.pause()
        assert app.screen.maximized is None and pane.region.height == normal
