"""The Scene tab: pick a task and rack variant, see its objects, render a preview to files."""

from __future__ import annotations

import logging

from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import Checkbox, DataTable, Input, Select, Static

from pvp.errors import ConfigError, PvpError
from pvp.tasks import DEFAULT_TASK, TASKS, task_named
from workbench.scene_outputs import FILES
from workbench.tui.background import off_thread
from workbench.tui.confirm import ConfirmReplace
from workbench.tui.forms import (
    FieldError,
    Tick,
    check_folder_out,
    field_row,
    fill_table,
    parse_int,
    parse_path,
    shown_path,
    text_input,
)
from workbench.tui.jobs import Job, JobOutcome
from workbench.tui.pane import WorkPane
from workbench.tui.scene_work import (
    PreviewSettings,
    SceneObjectRow,
    list_objects,
    render_preview,
    scene_config,
)

log = logging.getLogger(__name__)

MAX_SLOTS = 64
OBJECT_COLUMNS = ("object", "category", "colour")


def _colour(name: str, rgba: tuple[float, float, float, float]) -> Text:
    r, g, b = (int(255 * c) for c in rgba[:3])
    return Text.assemble(("■ ", f"rgb({r},{g},{b})"), name)


class ScenePane(WorkPane):
    """Task, slots and held plate; the object list; ctrl+r renders the preview files."""

    BINDINGS = [
        Binding("ctrl+r", "render", "Render preview", tooltip="Render every camera to files"),
    ]
    FIELDS = {"--slots": "Slots", "--seed": "Seed", "--out": "Out"}

    def __init__(self) -> None:
        super().__init__("Scene", "f1", id="scene")
        self.objects: tuple[SceneObjectRow, ...] = ()

    def compose(self) -> ComposeResult:
        with Horizontal(classes="columns"):
            with Vertical(classes="form"):
                yield field_row(
                    "Task",
                    Select(
                        [(t, t) for t in TASKS],
                        value=DEFAULT_TASK,
                        allow_blank=False,
                        compact=True,
                        id="scene-task",
                    ),
                )
                yield field_row("Slots", text_input("scene-slots", "10", "rack slots"))
                yield field_row(
                    "Plate", Select([], prompt="first plate", compact=True, id="scene-plate")
                )
                yield field_row("", Tick("hold the plate", True, id="scene-grasp"))
                yield field_row("Seed", text_input("scene-seed", "0"))
                yield field_row("Out", text_input("scene-out", "scene_preview", "folder"))
                yield Static("", classes="form-error")
                yield Static("ctrl+r renders the preview", classes="status")
            with Vertical(classes="side"):
                yield DataTable(id="scene-objects", cursor_type="row", zebra_stripes=True)

    def on_mount(self) -> None:
        fill_table(self.query_one("#scene-objects", DataTable), OBJECT_COLUMNS, [])
        # After the first frame: building the scene loads MuJoCo, which would hold it up.
        self.call_after_refresh(self.refresh_objects)

    # ----- the object list -------------------------------------------------------------------
    def _slots(self) -> int | None:
        """The rack's slots (None for the table), refused unless the rack they make is valid."""
        task = str(self.query_one("#scene-task", Select).value)
        if not task_named(task).has_rack:
            return None
        text = self.query_one("#scene-slots", Input).value
        slots = parse_int("scene-slots", text, "slots", 1, MAX_SLOTS)
        try:
            scene_config(task, slots)  # the rack's own limits: plates per slot, the arm's reach
        except ConfigError as exc:
            raise FieldError("scene-slots", str(exc)) from None
        return slots

    @on(Select.Changed, "#scene-task")
    def _task_changed(self, event: Select.Changed) -> None:
        has_rack = task_named(str(event.value)).has_rack
        self.query_one("#scene-slots", Input).disabled = not has_rack
        self.refresh_objects()

    @on(Input.Submitted, "#scene-slots")
    @on(Input.Blurred, "#scene-slots")
    def _slots_done(self) -> None:
        self.refresh_objects()

    def refresh_objects(self) -> None:
        """List the objects of the chosen variant (built on a thread of its own)."""
        task = str(self.query_one("#scene-task", Select).value)
        try:
            slots = self._slots()
        except FieldError as exc:
            self.form_error(exc)
            return
        self._list(task, slots)

    @work(exclusive=True, group="scene-objects", exit_on_error=False)
    async def _list(self, task: str, slots: int | None) -> None:
        try:
            objects = await off_thread(list_objects, task, slots)
        except PvpError as exc:
            self.form_error(FieldError("scene-slots", str(exc)))
            return
        except Exception as exc:  # noqa: BLE001 - a fault is shown, not lost with the thread
            log.exception("listing the %s scene's objects failed", task)
            why = f"could not build the scene ({type(exc).__name__}: {exc}); see the log"
            self.form_error(FieldError("scene-task", why))
            return
        self._show_objects(objects)

    def _show_objects(self, objects: tuple[SceneObjectRow, ...]) -> None:
        self.objects = objects
        rows = [(o.name, (o.name, o.category, _colour(o.colour, o.rgba))) for o in objects]
        fill_table(self.query_one("#scene-objects", DataTable), OBJECT_COLUMNS, rows)
        plates = [o.name for o in objects if o.category == "plate"]
        select = self.query_one("#scene-plate", Select)
        keep = select.value if select.value in plates else Select.NULL
        select.set_options([(p, p) for p in plates])
        select.value = keep
        select.disabled = not plates

    # ----- rendering ---------------------------------------------------------------------------
    def read_form(self) -> PreviewSettings:
        """The preview settings, or a :class:`FieldError` naming the bad field."""
        plate = self.query_one("#scene-plate", Select).value
        slots = self._slots()
        seed = parse_int(
            "scene-seed", self.query_one("#scene-seed", Input).value, "seed", 0, 2**31 - 1
        )
        out = parse_path(
            "scene-out", self.query_one("#scene-out", Input).value, "out", self.app.workdir
        )
        check_folder_out("scene-out", out)
        return PreviewSettings(
            task=str(self.query_one("#scene-task", Select).value),
            slots=slots,
            plate=None if plate is Select.NULL else str(plate),
            grasp=self.query_one("#scene-grasp", Checkbox).value,
            seed=seed,
            out=out,
        )

    def action_render(self) -> None:
        """Render the preview files on a worker thread, asking first if it would replace an
        earlier preview's files (as ``scene`` refuses to without ``--force``)."""
        try:
            settings = self.read_form()
        except FieldError as exc:
            self.form_error(exc)
            return
        self.clear_form_error()
        taken = [name for name in FILES if (settings.out / name).exists()]
        if not taken:
            self._start_render(settings)
            return
        shown = shown_path(settings.out, self.app.workdir)
        self.app.push_screen(
            ConfirmReplace(shown, taken), lambda yes: self._start_render(settings) if yes else None
        )

    def _start_render(self, settings: PreviewSettings) -> None:
        self.start_job(f"render {settings.task} preview", lambda job: render_preview(settings))

    def job_finished(self, job: Job, outcome: JobOutcome) -> None:
        if outcome.status == "done":
            image, root = outcome.value, self.app.workdir
            self.set_status(
                f"preview image:\n{shown_path(image, root)}\n"
                f"(every camera and objects.json beside it)"
            )
            self.app.notify(f"wrote {image}", title="Scene preview")
        elif outcome.status == "cancelled":
            self.set_status("render cancelled; nothing written")
