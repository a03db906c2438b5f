"""The workbench's terminal app: one tab per stage, a log pane, key bindings in the footer.

Every tab is a :class:`~workbench.tui.pane.WorkPane` whose bindings show in the footer while
the focus is in it; the tab bar and the log never take the focus, so a tab's keys work
wherever the focus is. Each binding of every tab is also a command palette entry (ctrl+p).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from pathlib import Path

from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding
from textual.screen import Screen
from textual.widgets import Footer, TabbedContent, Tabs

from workbench.tui.collect_tab import CollectPane
from workbench.tui.compare_tab import ComparePane
from workbench.tui.confirm import ConfirmQuit
from workbench.tui.datasets_tab import DatasetsPane
from workbench.tui.log_pane import LogCapture, LogPane
from workbench.tui.pane import WorkPane
from workbench.tui.scene_tab import ScenePane
from workbench.tui.teach_tab import TeachPane
from workbench.tui.train_tab import TrainPane

log = logging.getLogger(__name__)

TABS = ("scene", "teach", "collect", "datasets", "train", "compare")  # F1 to F6, in order


class WorkbenchApp(App[None]):
    """Scenes, teaching, PvP collection, datasets, training and the comparison in one terminal.

    Args:
        workdir: The working folder: relative paths in forms start here, and the Datasets
            tab lists the dataset files under it. Default: the current folder.
    """

    TITLE = "pvp-workbench"
    CSS_PATH = Path(__file__).with_name("workbench.tcss")
    AUTO_FOCUS = None  # the focus goes into the tab on show (on_mount), not the first widget
    BINDINGS = [
        *(
            Binding(f"f{i}", f"show_tab('{tab}')", tab.capitalize(), show=False)
            for i, tab in enumerate(TABS, start=1)
        ),
        Binding("ctrl+l", "toggle_log", "Log", tooltip="Show or hide the log pane"),
        # Reached only when the focus is outside the tab on show (none after a disabled field
        # or a click on the tab bar): the tab's own keys must work whatever has the focus.
        Binding("ctrl+r", "tab_key('ctrl+r')", show=False),
        Binding("escape", "tab_key('escape')", show=False),
        Binding("ctrl+q", "quit", "Quit", priority=True, tooltip="Quit (asks if work runs)"),
    ]

    def __init__(self, workdir: Path | None = None) -> None:
        super().__init__()
        self.workdir = Path(workdir or Path.cwd()).resolve()
        self._capture: LogCapture | None = None
        self._panes: list[WorkPane] = []
        self.stopping = False

    def compose(self) -> ComposeResult:
        self._panes = [
            ScenePane(),
            TeachPane(),
            CollectPane(),
            DatasetsPane(),
            TrainPane(),
            ComparePane(),
        ]
        with TabbedContent(id="tabs"):
            yield from self._panes
        yield LogPane()
        yield Footer()

    def on_mount(self) -> None:
        self._capture = LogCapture(self.query_one(LogPane))
        self._capture.start()
        self.query_one(TabbedContent).query_one(Tabs).can_focus = False
        log.info("working folder %s", self.workdir)
        self.call_after_refresh(self._focus_pane)

    def on_unmount(self) -> None:
        for pane in self.panes():
            if pane.job is not None:
                pane.job.cancel()
        if self._capture is not None:
            self._capture.stop()

    # ----- tabs ----------------------------------------------------------------------------------
    def panes(self) -> list[WorkPane]:
        """The tabs, in order."""
        return list(self._panes)

    def active_pane(self) -> WorkPane:
        """The tab on show."""
        tabs = self.query_one(TabbedContent)
        return tabs.get_pane(tabs.active)  # type: ignore[return-value]

    def action_show_tab(self, tab: str) -> None:
        """Show a tab and put the focus in it (at once, so the next key goes to it)."""
        self.query_one(TabbedContent).active = tab
        self._focus_pane()

    def on_tabbed_content_tab_activated(self, _event: TabbedContent.TabActivated) -> None:
        self.call_after_refresh(self._focus_pane)
        pane = self.active_pane()
        if isinstance(pane, DatasetsPane):
            pane.action_refresh()

    async def action_tab_key(self, key: str) -> None:
        """Run the action the tab on show binds to ``key``, and give the tab the focus."""
        pane = self.active_pane()
        if pane.screen is not self.screen:  # a dialog is up: the tab's keys wait for it
            return
        self._focus_pane()
        bindings = (b for cls in type(pane).__mro__ for b in getattr(cls, "BINDINGS", ()))
        for binding in bindings:
            if isinstance(binding, Binding) and binding.key == key:
                if pane.check_action(binding.action, ()) is not False:
                    await pane.run_action(binding.action)
                return

    def _focus_pane(self) -> None:
        pane = self.active_pane()
        if self.focused is not None and pane in self.focused.ancestors:
            return
        for widget in pane.query("*"):
            if widget.focusable:
                self.screen.set_focus(widget)  # now: Widget.focus() would wait for a later turn
                return

    def action_toggle_log(self) -> None:
        """Show or hide the log pane."""
        pane = self.query_one(LogPane)
        if self.screen.maximized is pane:
            self.screen.minimize()
        pane.display = not pane.display

    def maximize_log(self) -> None:
        """Let the log fill the screen (the palette's Minimize puts it back).

        Textual's own Maximize takes the focused widget, and the log never has the focus: it
        filled the screen with the tab and so hid the log.
        """
        pane = self.query_one(LogPane)
        pane.display = True
        self.screen.maximize(pane, container=False)

    def datasets_changed(self) -> None:
        """A job wrote a dataset: rescan the working folder."""
        self.query_one(DatasetsPane).action_refresh()

    # ----- command palette ---------------------------------------------------------------------
    def get_system_commands(self, screen: Screen) -> Iterable[SystemCommand]:
        yield from super().get_system_commands(screen)
        if screen.maximized is None and screen.query(LogPane):
            yield SystemCommand("Log: maximize", "Let the log fill the screen", self.maximize_log)
        for pane in self.panes():
            name = pane.tab_name
            yield SystemCommand(
                f"Go to {name} ({pane.tab_key})",
                f"Show the {name} tab",
                lambda tab=pane.id: self.action_show_tab(tab),
            )
            for binding in pane.bindings():
                if binding.description and pane.available(binding.action):
                    yield SystemCommand(
                        f"{name}: {binding.description} ({binding.key})",
                        binding.tooltip or binding.description,
                        lambda p=pane, action=binding.action: self._run_pane_action(p, action),
                    )

    def _run_pane_action(self, pane: WorkPane, action: str) -> None:
        self.action_show_tab(pane.id or "")
        self.call_later(pane.run_action, action)

    # ----- quitting ----------------------------------------------------------------------------
    async def action_quit(self) -> None:
        """Quit; with work running, ask first, then stop it cleanly."""
        running = [pane.job.title for pane in self.panes() if pane.job is not None]
        if not running:
            self.exit()
        elif self.stopping:
            self.notify("stopping: waiting for the running jobs to finish their current step")
        else:
            self.push_screen(ConfirmQuit(running), self._quit_answered)

    def _quit_answered(self, yes: bool | None) -> None:
        if yes:
            self.stopping = True
            self.run_worker(self._stop_and_exit(), name="quit")

    async def _stop_and_exit(self) -> None:
        workers = []
        for pane in self.panes():
            if pane.job is not None and pane.worker is not None:
                pane.job.cancel()
                workers.append(pane.worker)
        self.notify("stopping after the current step of every job", title="Quitting")
        log.info("quitting: stopping %d jobs", len(workers))
        await self.workers.wait_for_complete(workers)
        self.exit()
