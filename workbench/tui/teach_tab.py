"""The Teach tab: the browser teach view (URL, recording, demos saved and dropped) and the
simulated teacher."""

from __future__ import annotations

from typing import TYPE_CHECKING

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import Checkbox, Input, ProgressBar, Static

from pvp.words import counted
from workbench.address import VIEW_HOST, VIEW_PORT
from workbench.tui.forms import (
    FieldError,
    Tick,
    check_dataset_out,
    field_row,
    make_parent,
    parse_int,
    parse_path,
    text_input,
)
from workbench.tui.jobs import Job, JobOutcome
from workbench.tui.pane import WorkPane
from workbench.tui.teach_work import (
    TeacherProgress,
    TeachResult,
    TeachSettings,
    ViewStarted,
    run_simulated_teacher,
    run_teach_view,
)

if TYPE_CHECKING:
    from workbench.tui.teach_counting import CountingTeachApp

POLL_SECONDS = 0.5
VIEW_TITLE = "teach view"


class TeachPane(WorkPane):
    """Start and stop the browser view; run the simulated teacher."""

    BINDINGS = [
        Binding("ctrl+r", "start_view", "Start view", tooltip="Serve the teach view"),
        Binding("ctrl+r", "stop_view", "Stop view", tooltip="Stop the teach view"),
        Binding("ctrl+t", "simulate", "Simulated teacher", tooltip="Record demos headless"),
    ]
    FIELDS = {
        "--out": "Out",
        "--resume": "Resume",
        "--port": "Port",
        "--seed": "Seed",
        "--episodes": "Demos",
    }
    TICKS = ("--resume",)

    def __init__(self) -> None:
        super().__init__("Teach", "f2", id="teach")
        self.url = ""
        self.teach_app: CountingTeachApp | None = None

    def compose(self) -> ComposeResult:
        with Horizontal(classes="columns"):
            with Vertical(classes="form"):
                yield field_row("Out", text_input("teach-out", "data/human.hdf5", "file.hdf5"))
                yield field_row("", Tick("resume the file", False, id="teach-resume"))
                yield field_row("Port", text_input("teach-port", str(VIEW_PORT)))
                yield field_row("Seed", text_input("teach-seed", "0"))
                yield field_row("Demos", text_input("teach-demos", "8", "for ctrl+t"))
                yield Static("", classes="form-error")
                yield Static(
                    "ctrl+r serves the browser view; ctrl+t has the simulated teacher "
                    "record until the file holds Demos demos",
                    classes="status",
                )
            with Vertical(classes="side"):
                yield Static("view: stopped", id="teach-state")
                yield ProgressBar(total=None, show_eta=False, id="teach-progress")

    def on_mount(self) -> None:
        self.query_one("#teach-progress").display = False
        self.set_interval(POLL_SECONDS, self._poll)

    def available(self, action: str) -> bool:
        viewing = self.job is not None and self.job.title == VIEW_TITLE
        if action == "stop_view":
            return viewing
        if action in ("start_view", "simulate"):
            return self.job is None
        if action == "cancel":
            return self.job is not None and not viewing
        return True

    # ----- form --------------------------------------------------------------------------------
    def read_form(self) -> TeachSettings:
        """The settings, or a :class:`FieldError` naming the bad field."""
        value = lambda name: self.query_one(f"#teach-{name}", Input).value  # noqa: E731
        out = parse_path("teach-out", value("out"), "out", self.app.workdir, ".hdf5")
        resume = self.query_one("#teach-resume", Checkbox).value
        check_dataset_out("teach-out", out, resume)
        return TeachSettings(
            out=out,
            host=VIEW_HOST,
            port=parse_int("teach-port", value("port"), "port", 1, 65535),
            resume=resume,
            seed=parse_int("teach-seed", value("seed"), "seed", 0, 2**31 - 1),
            demos=parse_int("teach-demos", value("demos"), "sim demos", 1, 100_000),
        )

    def _settings(self) -> TeachSettings | None:
        try:
            settings = self.read_form()
            make_parent("teach-out", settings.out)
        except FieldError as exc:
            self.form_error(exc)
            return None
        self.clear_form_error()
        return settings

    # ----- actions -----------------------------------------------------------------------------
    def action_start_view(self) -> None:
        """Serve the teach view on the port; demos go to the file."""
        settings = self._settings()
        if settings is not None:
            self.start_job(VIEW_TITLE, lambda job: run_teach_view(job, settings))

    def action_stop_view(self) -> None:
        """Stop the view (a demo being recorded is not saved)."""
        if self.job is not None and self.job.title == VIEW_TITLE:
            self.job.cancel()
            self.set_status("stopping the teach view")

    def action_simulate(self) -> None:
        """Let the simulated teacher record demos until the file holds "sim demos"."""
        settings = self._settings()
        if settings is not None:
            self.query_one("#teach-progress", ProgressBar).update(total=settings.demos, progress=0)
            self.query_one("#teach-progress").display = True
            self.start_job("simulated teacher", lambda job: run_simulated_teacher(job, settings))

    # ----- progress ----------------------------------------------------------------------------
    def show_progress(self, update: object) -> None:
        if isinstance(update, ViewStarted):
            self.url, self.teach_app = update.url, update.app
            self.set_status(f"teach view at {update.url} (open it in a browser)")
            self._poll()
        elif isinstance(update, TeacherProgress):
            self.query_one("#teach-progress", ProgressBar).update(progress=update.in_file)
            self.query_one("#teach-state", Static).update(
                f"simulated teacher: {update.in_file}/{update.wanted} demos in the file, "
                f"{update.failed} failed placements discarded"
            )

    def _poll(self) -> None:
        app = self.teach_app
        if app is None:
            return
        recording = app.session is not None and app.session.recording
        lines = [
            f"view: {self.url}",
            f"recording: {'yes' if recording else 'no'}",
            f"saved: {app.saved}   discarded: {app.discarded}",
        ]
        if app.message:
            lines.append(app.message)
        self.query_one("#teach-state", Static).update("\n".join(lines))

    def job_finished(self, job: Job, outcome: JobOutcome) -> None:
        self.teach_app, self.url = None, ""
        self.query_one("#teach-progress").display = False
        result = outcome.value if isinstance(outcome.value, TeachResult) else None
        if job.title == VIEW_TITLE:
            self.query_one("#teach-state", Static).update("view: stopped")
            if result is not None:
                self.set_status(
                    f"teach view stopped: {counted(result.saved, 'demo')} saved, "
                    f"{result.discarded} discarded"
                )
        elif outcome.status == "done" and result is not None:
            self.set_status(
                f"simulated teacher: {counted(result.saved, 'demo')} saved, "
                f"{counted(result.failed, 'failed placement')} discarded"
            )
        elif outcome.status == "cancelled":
            self.set_status("simulated teacher cancelled; the demos saved so far are kept")
        if outcome.status != "failed":
            self.app.datasets_changed()
