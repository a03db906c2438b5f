"""What the Train and Compare tabs share: a study run from a form, its progress bar over the
whole sweep, the results per arm and size, success against dataset size drawn in the
terminal, and the report's path.

The table and the chart are computed by :func:`analysis.stats.cells` from run records (as
the report is), so they show what report.md will say: the mean over seeds and its standard
deviation per arm and size, and the Wilson 95 % interval of the success rate over all the
cell's rollouts. They fill as runs finish and are replaced by results.json when the study
ends; what the output folder holds is shown when the app starts.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from textual import on, work
from textual.app import ComposeResult
from textual.widgets import DataTable, Input, ProgressBar, Select
from textual.widgets.select import InvalidSelectValueError
from textual_plotext import PlotextPlot

from analysis.settings import StudySettings
from pvp.errors import PvpError
from pvp.words import counted
from workbench.tui.background import off_thread
from workbench.tui.forms import (
    FieldError,
    check_folder_out,
    fill_table,
    parse_int,
    parse_path,
    shown_path,
)
from workbench.tui.jobs import Job, JobOutcome
from workbench.tui.kept_settings import as_flags, given_as_stored, unfielded
from workbench.tui.pane import WorkPane
from workbench.tui.study_work import (
    RunRecorded,
    StoredStudy,
    StudyDone,
    StudyProgress,
    StudyRequest,
    run_study_job,
    stored_study,
)

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    from analysis.runs import RunRecord
    from analysis.stats import Cell

# Short labels, and the seeds' count left to placed's denominator: at 80x24 the table has 42
# columns beside the form, with its scrollbar.
RESULT_COLUMNS = ("data", "N", "%±sd", "placed", "95% CI")
MAX_WORKERS = 256


def result_rows(found: Sequence[Cell]) -> list[tuple[str, tuple[str, ...]]]:
    """The results table's rows, keyed ``arm/N``: the seeds' mean success and its standard
    deviation, placed of rolled out over every seed, and the Wilson 95 % interval, in percent."""
    return [
        (
            f"{c.arm}/{c.demos}",
            (
                c.arm,
                str(c.demos),
                f"{100 * c.mean:.0f}±{100 * c.std:.0f}",
                f"{c.successes}/{c.rollouts}",
                f"{100 * c.interval.low:.0f}-{100 * c.interval.high:.0f}",
            ),
        )
        for c in found
    ]


def _cells(records: list[RunRecord]) -> list[Cell]:
    """The records' cells; no records, no import of the statistics (SciPy) at start-up."""
    if not records:
        return []
    from analysis.stats import cells

    return cells(records)


def _read_stored(out: Path) -> StoredStudy | None:
    import analysis.stats  # noqa: F401  (SciPy: here, so that the table's import is free)

    return stored_study(out)


def parse_workers(field: str, text: str, preset_name: str) -> int:
    """Worker processes from a field; blank: one per group of cores a run's threads use.

    Raises:
        FieldError: Not an integer in [1, 256].
    """
    from pvp.executor import default_workers
    from pvp.policy.config import preset

    if not text.strip():
        return default_workers(preset(preset_name).train.threads)
    return parse_int(field, text, "workers", 1, MAX_WORKERS)


def check_placed(field: str, path: Path, largest: int, shown: str) -> None:
    """Refuse a dataset file that is missing, not a dataset, or holds fewer placed demos than
    the largest size (read from its metadata).

    Raises:
        FieldError: On ``field``, with the fix.
    """
    from pvp.dataset import open_dataset
    from pvp.errors import DatasetError

    if not path.is_file():
        raise FieldError(field, f"{shown} is not a file; collect or teach one first")
    try:
        placed = len(open_dataset(path).placed_indices())
    except DatasetError as exc:
        raise FieldError(field, str(exc)) from None
    if largest > placed:
        raise FieldError(
            field,
            f"size {largest} is more than {shown} holds ({placed} placed demos); "
            "collect more or give smaller sizes",
        )


class StudyPane(WorkPane):
    """A tab that runs one kind of study into an output folder.

    Subclasses compose their form, then :meth:`compose_side`; implement :meth:`read_request`;
    and bind their run action to :meth:`start_study`. Widget ids start with the tab's id.

    Args:
        study: The kind of study this tab runs (``compare``, ``sizes``).
        verb: What the job does, for its title ("compare", "train").
    """

    def __init__(self, name: str, key: str, id: str, study: str, verb: str) -> None:
        super().__init__(name, key, id=id)
        self.study = study
        self.verb = verb
        self.arms: tuple[str, ...] = ()
        self.records: dict[str, RunRecord] = {}
        self.drawn: dict[str, tuple[list[int], list[float]]] = {}  # the chart: arm -> (N, mean)
        self.out: Path | None = None
        self.stored: dict[str, Any] | None = None  # the settings of the study in self.out

    def widget_id(self, name: str) -> str:
        """The id of one of this tab's widgets."""
        return f"{self.id}-{name}"

    def compose_side(self) -> ComposeResult:
        """The progress bar, the results table and the chart."""
        yield ProgressBar(total=1, show_eta=False, id=self.widget_id("progress"))
        yield DataTable(id=self.widget_id("results"), cursor_type="row", zebra_stripes=True)
        yield PlotextPlot(id=self.widget_id("chart"))

    def on_mount(self) -> None:
        self.show_records((), {})
        self.call_after_refresh(self.load_stored)  # after the first frame: the study loads torch

    # ----- the output folder's study -------------------------------------------------------------
    def out_path(self) -> Path:
        """The output folder the form names.

        Raises:
            FieldError: The field is empty, or names a file.
        """
        field = self.widget_id("out")
        out = parse_path(field, self.query_one(f"#{field}", Input).value, "out", self.app.workdir)
        if out.exists() and not out.is_dir():
            raise FieldError(field, f"{shown_path(out, self.app.workdir)} is a file; give a folder")
        return out

    def load_stored(self) -> None:
        """Show the study the output folder holds (read on a worker)."""
        try:
            out = self.out_path()
        except FieldError:
            return
        self._load(out)

    @work(exclusive=True, group="study-results", exit_on_error=False)
    async def _load(self, out: Path) -> None:
        stored = await off_thread(_read_stored, out)  # another folder's load cancels this wait
        if stored is not None:
            self._show_stored(out, stored)

    def _show_stored(self, out: Path, stored: StoredStudy) -> None:
        if self.job is not None or stored.study != self.study:
            return
        self.out, self.stored = out, stored.settings
        try:
            self.fill_form(stored.settings)
        except (KeyError, TypeError, ValueError, IndexError, InvalidSelectValueError):
            # settings of another version, or edited by hand
            log.info("%s: its settings do not all fit the form; check it before ctrl+r", out)
        self.show_records(stored.arms, {r.key: r for r in stored.records})
        bar = self.query_one(f"#{self.widget_id('progress')}", ProgressBar)
        bar.update(total=1, progress=1 if stored.finished else 0)
        where = shown_path(out, self.app.workdir)
        flags = as_flags(self.kept(out))
        keeps = f"; ctrl+r keeps its {flags}" if flags else ""
        if stored.finished:
            self.set_status(f"report: {where}/report.md (finished earlier{keeps})")
        else:
            self.set_status(
                f"{where} holds an unfinished study: {counted(len(stored.records), 'run')} kept; "
                f"ctrl+r with its settings continues it{keeps}"
            )

    @on(Input.Submitted)
    def _out_changed(self, event: Input.Submitted) -> None:
        if event.input.id == self.widget_id("out"):
            self.load_stored()

    # ----- running -------------------------------------------------------------------------------
    def read_request(self) -> StudyRequest:
        """The study the form asks for, checked; or a :class:`FieldError`."""
        raise NotImplementedError

    def fill_form(self, settings: dict[str, Any]) -> None:
        """Show a stored study's settings in the form, so that ctrl+r continues that study."""

    def kept(self, out: Path) -> dict[str, Any]:
        """The settings without a field of the study in ``out`` (its --seed, --chunk, --mode,
        --component) when the form shows that study, so that ctrl+r keeps them; else none."""
        if self.stored is None or self.out != out:
            return {}
        return unfielded(self.stored)

    def given(self, out: Path, index: int, path: Path) -> str:
        """Dataset ``index``'s file as the study in ``out`` spells it, when the form shows that
        study and names the same file; else ``path`` as the form gives it."""
        stored = None
        if self.stored is not None and self.out == out:
            try:
                stored = self.stored["datasets"][index]["given"]
            except (KeyError, IndexError, TypeError):  # settings edited by hand
                stored = None
        return given_as_stored(path, stored if isinstance(stored, str) else None)

    def set_fields(self, values: dict[str, str]) -> None:
        """Put values into this tab's inputs and choices by field name (the id less the tab's)."""
        for name, value in values.items():
            widget = self.query_one(f"#{self.widget_id(name)}", Input | Select)
            with widget.prevent(Select.Changed):  # a stored study's choice sets nothing else
                widget.value = value

    def check_out(self, settings: StudySettings, out: Path) -> None:
        """Refuse an output folder that cannot be made or written, or that holds another
        study (the engine's own check).

        Raises:
            FieldError: On the out field.
        """
        from analysis.sweep import check_study
        from pvp.errors import OutputError

        check_folder_out(self.widget_id("out"), out)
        try:
            check_study(settings, out)
        except OutputError as exc:
            raise FieldError(self.widget_id("out"), str(exc)) from None

    def start_study(self) -> None:
        """Check the form, then run the study on a worker thread."""
        try:
            request = self.read_request()
        except FieldError as exc:
            self.form_error(exc)
            return
        except PvpError as exc:  # a rule of the study's settings that no field checks itself
            self.form_error(FieldError(self.widget_id("form"), str(exc)))
            return
        self.clear_form_error()
        s = request.settings
        self.out, self.stored = request.out, s.to_json()
        self.show_records(tuple(a.label for a in s.arms), {})
        self.query_one(f"#{self.widget_id('progress')}", ProgressBar).update(total=None, progress=0)
        policies = len(s.arms) * len(s.sizes) * s.seeds
        title = f"{self.verb} {counted(policies, 'policy', 'policies')}"
        self.start_job(title, lambda job: run_study_job(job, request))

    def show_progress(self, update: object) -> None:
        if isinstance(update, StudyProgress):
            bar = self.query_one(f"#{self.widget_id('progress')}", ProgressBar)
            bar.update(total=update.total, progress=update.done)
            self.set_status(f"{update.done}/{update.total}: {update.what}")
        elif isinstance(update, RunRecorded):
            self.records[update.record.key] = update.record
            self.show_records(self.arms, self.records)

    def job_finished(self, job: Job, outcome: JobOutcome) -> None:
        from analysis.sweep import finished_runs

        where = shown_path(self.out, self.app.workdir) if self.out is not None else "the folder"
        if outcome.status == "done":
            done: StudyDone = outcome.value
            results = done.results
            arms = tuple(a.label for a in results.settings.arms)
            self.show_records(arms, {r.key: r for r in results.runs})
            report = shown_path(done.report, self.app.workdir)
            self.set_status(
                f"report: {report} ({counted(len(results.runs), 'policy', 'policies')}, "
                f"{done.reused} reused; "
                f"{done.seconds:.0f} s)"
            )
            self.app.notify(f"report written: {report}", title=self.tab_name)
        elif outcome.status == "cancelled":
            kept = finished_runs(self.out) if self.out is not None else 0
            self.set_status(
                f"cancelled: {kept} finished runs and the data are kept in {where}; no report "
                "yet (ctrl+r continues)"
            )
        bar = self.query_one(f"#{self.widget_id('progress')}", ProgressBar)
        if bar.total is None:  # ended (failed, cancelled) before its first progress report
            bar.update(total=1, progress=0)
        if self.out is not None and (self.out / "data").is_dir():
            self.app.datasets_changed()

    # ----- table and chart -----------------------------------------------------------------------
    def show_records(self, arms: tuple[str, ...], records: dict[str, RunRecord]) -> None:
        """Show run records in the table and the chart, per arm (in ``arms`` order) and size."""
        self.arms, self.records = arms, dict(records)
        order = {arm: i for i, arm in enumerate(arms)}
        found = sorted(
            _cells(list(self.records.values())),
            key=lambda c: (order.get(c.arm, len(order)), c.demos),
        )
        table = self.query_one(f"#{self.widget_id('results')}", DataTable)
        fill_table(table, RESULT_COLUMNS, result_rows(found), squeeze=0)
        self.drawn = {}
        for c in found:
            sizes, means = self.drawn.setdefault(c.arm, ([], []))
            sizes.append(c.demos)
            means.append(c.mean)
        self._draw()

    def _draw(self) -> None:
        plot = self.query_one(f"#{self.widget_id('chart')}", PlotextPlot)
        plt = plot.plt
        plt.clear_data()
        plt.clear_figure()
        plt.title("success rate against training demos")
        every_size: set[int] = set()
        for arm, (sizes, means) in self.drawn.items():
            every_size.update(sizes)
            plt.plot(sizes, means, marker="dot", label=arm)
        if every_size:
            plt.xticks(sorted(every_size))
        plt.ylim(0, 1)
        plt.yticks([0, 0.5, 1])
        plt.xlabel("demos (mean success over seeds)")
        plot.refresh()
