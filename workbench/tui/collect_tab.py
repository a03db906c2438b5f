"""The Collect tab: PvP collection with a live progress bar, watchable in the browser."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import Checkbox, Input, Label, ProgressBar, Select, Static

from pvp.collection.config import (
    ABLATIONS,
    DEFAULT_SCHEDULE,
    MAX_EPISODES,
    SCHEDULES,
    CollectionConfig,
)
from pvp.errors import ConfigError
from pvp.sim.config import DEPTH_MODELS, CameraConfig, SceneConfig
from pvp.tasks import DEFAULT_TASK, TASKS
from pvp.words import counted
from workbench.tui.collect_work import (
    CollectProgress,
    CollectSettings,
    WatchStarted,
    run_collection,
)
from workbench.tui.forms import (
    FieldError,
    Tick,
    check_dataset_out,
    field_row,
    make_parent,
    parse_int,
    parse_path,
    shown_path,
    text_input,
)
from workbench.tui.jobs import Job, JobOutcome
from workbench.tui.pane import WorkPane

DEFAULT_DEPTH = CameraConfig().depth_model


def _select(field: str, values: tuple[str, ...], value: str) -> Select:
    return Select([(v, v) for v in values], value=value, allow_blank=False, compact=True, id=field)


class CollectPane(WorkPane):
    """The collection's settings, ctrl+r to start it, Esc to stop it between cycles."""

    BINDINGS = [Binding("ctrl+r", "collect", "Collect", tooltip="Start PvP collection")]
    FIELDS = {
        "--out": "Out",
        "--episodes": "Episodes",
        "--ablation": "Ablation",
        "--task": "Task",
        "--query": "Query",
        "--schedule": "Schedule",
        "--depth-model": "Depth",
        "--seed": "Seed",
        "--resume": "Resume",
        "--port": "Port",
    }
    TICKS = ("--resume",)

    def __init__(self) -> None:
        super().__init__("Collect", "f3", id="collect")
        self.last: CollectProgress | None = None
        self.out = None
        self.watch_url = ""

    def compose(self) -> ComposeResult:
        with Horizontal(classes="columns"):
            with Vertical(classes="form"):
                yield field_row("Out", text_input("collect-out", "data/pvp.hdf5", "file.hdf5"))
                yield field_row("Episodes", text_input("collect-episodes", "32"))
                yield field_row("Ablation", _select("collect-ablation", ABLATIONS, "ccg+tr"))
                yield field_row("Task", _select("collect-task", TASKS, DEFAULT_TASK))
                yield field_row("Query", text_input("collect-query", "", "plates / objects"))
                yield field_row(
                    "Schedule", _select("collect-schedule", SCHEDULES, DEFAULT_SCHEDULE)
                )
                yield field_row("Depth", _select("collect-depth", DEPTH_MODELS, DEFAULT_DEPTH))
                yield field_row("Seed", text_input("collect-seed", "0"))
                with Horizontal(classes="field-row"):
                    yield Label("", classes="field-label")
                    yield Tick("noise", False, id="collect-noise")
                    yield Tick("resume", False, id="collect-resume")
                with Horizontal(classes="field-row"):
                    yield Label("", classes="field-label")
                    yield Tick("watch, port", False, id="collect-watch")
                    yield Input("8081", compact=True, id="collect-port", classes="port")
                yield Static("", classes="form-error")
                yield Static("ctrl+r starts the collection", classes="status")
            with Vertical(classes="side"):
                yield ProgressBar(total=1, show_eta=False, id="collect-progress")
                yield Static("", id="collect-stats")

    # ----- form --------------------------------------------------------------------------------
    def read_form(self) -> CollectSettings:
        """The settings, or a :class:`FieldError` naming the bad field."""
        value = lambda name: self.query_one(f"#collect-{name}", Input).value  # noqa: E731
        choice = lambda name: str(self.query_one(f"#collect-{name}", Select).value)  # noqa: E731
        checked = lambda name: self.query_one(f"#collect-{name}", Checkbox).value  # noqa: E731
        out = parse_path("collect-out", value("out"), "out", self.app.workdir, ".hdf5")
        check_dataset_out("collect-out", out, checked("resume"))
        episodes = parse_int("collect-episodes", value("episodes"), "episodes", 1, MAX_EPISODES)
        seed = parse_int("collect-seed", value("seed"), "seed", 0, 2**31 - 1)
        watch = checked("watch")
        port = parse_int("collect-port", value("port"), "port", 1, 65535) if watch else None
        task = choice("task")
        try:
            config = CollectionConfig(
                task=task,
                ablation=choice("ablation"),
                query=value("query").strip(),
                noise=checked("noise"),
                seed=seed,
                schedule=choice("schedule"),
                scene=SceneConfig(task=task, camera=CameraConfig(depth_model=choice("depth"))),
            )
        except ConfigError as exc:
            raise FieldError("collect-query", str(exc)) from None
        return CollectSettings(config, episodes, out, checked("resume"), port)

    # ----- actions -----------------------------------------------------------------------------
    def action_collect(self) -> None:
        """Start the collection on a worker thread."""
        try:
            settings = self.read_form()
            make_parent("collect-out", settings.out)
        except FieldError as exc:
            self.form_error(exc)
            return
        self.clear_form_error()
        self.out, self.last, self.watch_url = settings.out, None, ""
        bar = self.query_one("#collect-progress", ProgressBar)
        bar.update(total=settings.episodes, progress=0)
        watch = f"; watch at port {settings.watch_port}" if settings.watch_port else ""
        self.query_one("#collect-stats", Static).update(f"planning the first grasp{watch}")
        title = f"collect {counted(settings.episodes, 'episode')}"
        self.start_job(title, lambda job: run_collection(job, settings))

    def show_progress(self, update: object) -> None:
        if isinstance(update, WatchStarted):
            self.watch_url = update.url
        elif isinstance(update, CollectProgress):
            self.last = update
            self.query_one("#collect-progress", ProgressBar).update(progress=update.episodes)
            watch = f"\nwatch at {self.watch_url}" if self.watch_url else ""
            self.query_one("#collect-stats", Static).update(
                f"{update.episodes}/{update.wanted} episodes\n"
                f"interventions {update.interventions}\n"
                f"regrasps {update.regrasps}\n"
                f"misses {update.misses}\n"
                f"{update.per_minute:.1f} episodes/min{watch}"
            )
            if self.job is not None and not self.job.cancelled:
                out = shown_path(self.out, self.app.workdir)
                self.set_status(f"collecting into {out}; Esc stops after this cycle")

    def job_finished(self, job: Job, outcome: JobOutcome) -> None:
        done = outcome.value if isinstance(outcome.value, CollectProgress) else self.last
        held = counted(done.episodes, "episode") if done is not None else "the episodes finished"
        out = shown_path(self.out, self.app.workdir)
        if outcome.status == "done":
            self.set_status(f"done: {out} holds {held}")
            self.app.notify(f"{self.out} holds {held}", title="Collection finished")
        elif outcome.status == "cancelled":
            self.set_status(f"cancelled: {out} keeps {held}")
            self.app.notify(f"{self.out} keeps {held}", title="Collection cancelled")
        self.app.datasets_changed()
