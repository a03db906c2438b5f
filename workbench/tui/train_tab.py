"""The Train tab: policies trained per size and seed, evaluated on shared held-out starts;
the results table and success against dataset size drawn in the terminal."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Input, ProgressBar, Select, Static
from textual.worker import get_current_worker
from textual_plotext import PlotextPlot

from pvp.policy.config import HEADS, PRESETS
from workbench.tui.forms import (
    FieldError,
    field_row,
    fill_table,
    parse_int,
    parse_path,
    parse_sizes,
    shown_path,
    text_input,
)
from workbench.tui.jobs import Job, JobOutcome
from workbench.tui.pane import WorkPane
from workbench.tui.train_work import (
    RunFinished,
    SweepProgress,
    SweepRow,
    SweepSettings,
    load_results,
    run_sweep,
)

RESULT_COLUMNS = ("data", "N", "seed", "steps", "NLL", "placed")


def _check_sizes(data, sizes: tuple[int, ...], shown: str) -> None:
    """Refuse sizes larger than the placed demos the file holds (read from its metadata)."""
    from pvp.dataset import open_dataset
    from pvp.errors import DatasetError

    try:
        placed = len(open_dataset(data).placed_indices())
    except DatasetError as exc:
        raise FieldError("train-data", str(exc)) from None
    if sizes[-1] > placed:
        raise FieldError(
            "train-sizes",
            f"size {sizes[-1]} is more than {shown} holds ({placed} placed demos); "
            "collect more or give smaller sizes",
        )


def _select(field: str, values: tuple[str, ...], value: str) -> Select:
    return Select([(v, v) for v in values], value=value, allow_blank=False, compact=True, id=field)


class TrainPane(WorkPane):
    """Sizes, seeds, preset and policy; ctrl+r trains and evaluates them all."""

    BINDINGS = [
        Binding("ctrl+r", "train", "Train and evaluate", tooltip="Run the sweep"),
    ]

    def __init__(self) -> None:
        super().__init__("Train", "f5", id="train")
        self.results: dict[str, SweepRow] = {}

    def compose(self) -> ComposeResult:
        with Horizontal(classes="columns"):
            with Vertical(classes="form"):
                yield field_row("Data", text_input("train-data", "data/pvp.hdf5", "file.hdf5"))
                yield field_row("Sizes", text_input("train-sizes", "8,16", "e.g. 8,16,32"))
                yield field_row("Seeds", text_input("train-seeds", "1", "seeds per size"))
                yield field_row("Preset", _select("train-preset", PRESETS, "cpu"))
                yield field_row("Policy", _select("train-policy", HEADS, "gmm"))
                yield field_row("Steps", text_input("train-steps", "", "preset default"))
                yield field_row("Rollouts", text_input("train-rollouts", "8"))
                yield field_row("Horizon", text_input("train-horizon", "100", "policy steps"))
                yield field_row("Runs", text_input("train-runs", "runs", "folder"))
                yield Static("", classes="form-error")
                yield Static("ctrl+r trains and evaluates every size and seed", classes="status")
            with Vertical(classes="side"):
                yield ProgressBar(total=1, show_eta=False, id="train-progress")
                yield DataTable(id="train-results", cursor_type="row", zebra_stripes=True)
                yield PlotextPlot(id="train-chart")

    def on_mount(self) -> None:
        fill_table(self.query_one("#train-results", DataTable), RESULT_COLUMNS, [])
        self._draw()
        self.load_results()

    def load_results(self) -> None:
        """Show the policies already evaluated in the runs folder (read on a worker)."""
        try:
            runs = parse_path(
                "train-runs", self.query_one("#train-runs", Input).value, "runs", self.app.workdir
            )
        except FieldError:
            return
        self._load(runs)

    @work(thread=True, exclusive=True, group="train-results", exit_on_error=False)
    def _load(self, runs: Path) -> None:
        rows = load_results(runs)
        if not get_current_worker().is_cancelled:
            self.app.call_from_thread(self._show_loaded, rows)

    def _show_loaded(self, rows: list[SweepRow]) -> None:
        for row in rows:
            self.add_result(row)

    @on(Input.Submitted, "#train-runs")
    def _runs_changed(self) -> None:
        self.load_results()

    # ----- form --------------------------------------------------------------------------------
    def read_form(self) -> SweepSettings:
        """The sweep's settings, or a :class:`FieldError` naming the bad field."""
        value = lambda name: self.query_one(f"#train-{name}", Input).value  # noqa: E731
        choice = lambda name: str(self.query_one(f"#train-{name}", Select).value)  # noqa: E731
        root = self.app.workdir
        data = parse_path("train-data", value("data"), "data", root, ".hdf5")
        if not data.is_file():
            raise FieldError("train-data", f"{data} is not a file; collect or teach one first")
        steps_text = value("steps").strip()
        sizes = parse_sizes("train-sizes", value("sizes"))
        _check_sizes(data, sizes, shown_path(data, root))
        return SweepSettings(
            data=data,
            sizes=sizes,
            seeds=parse_int("train-seeds", value("seeds"), "seeds", 1, 100),
            preset=choice("preset"),
            policy=choice("policy"),
            steps=parse_int("train-steps", steps_text, "steps", 1, 10_000_000)
            if steps_text
            else None,
            rollouts=parse_int("train-rollouts", value("rollouts"), "rollouts", 1, 10_000),
            horizon=parse_int("train-horizon", value("horizon"), "horizon", 1, 10_000),
            runs=parse_path("train-runs", value("runs"), "runs", root),
        )

    # ----- actions -----------------------------------------------------------------------------
    def action_train(self) -> None:
        """Train and evaluate every size and seed on a worker thread."""
        try:
            settings = self.read_form()
        except FieldError as exc:
            self.form_error(exc)
            return
        self.clear_form_error()
        self.query_one("#train-progress", ProgressBar).update(total=None, progress=0)
        runs = len(settings.sizes) * settings.seeds
        self.start_job(f"train {runs} policies", lambda job: run_sweep(job, settings))

    def show_progress(self, update: object) -> None:
        if isinstance(update, SweepProgress):
            bar = self.query_one("#train-progress", ProgressBar)
            bar.update(total=update.total, progress=update.done)
            self.set_status(update.text)
        elif isinstance(update, RunFinished):
            self.add_result(update.row)

    def add_result(self, row: SweepRow) -> None:
        """Show one evaluated policy in the table and the chart (a rerun replaces its row)."""
        self.results[str(row.folder)] = row
        cells = [
            (
                key,
                (
                    r.label,
                    str(r.demos),
                    str(r.seed),
                    str(r.steps),
                    f"{r.train_nll:.2f}",
                    f"{r.successes}/{r.rollouts}",
                ),
            )
            for key, r in self.results.items()
        ]
        fill_table(self.query_one("#train-results", DataTable), RESULT_COLUMNS, cells)
        self._draw()

    def _draw(self) -> None:
        plot = self.query_one("#train-chart", PlotextPlot)
        plt = plot.plt
        plt.clear_data()
        plt.clear_figure()
        plt.title("success rate against training demos")
        by_label: dict[str, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
        for row in self.results.values():
            by_label[row.label][row.demos].append(row.success_rate)
        every_size = set()
        for label, sizes in sorted(by_label.items()):
            xs = sorted(sizes)
            every_size.update(xs)
            plt.plot(xs, [sum(sizes[x]) / len(sizes[x]) for x in xs], marker="dot", label=label)
        if every_size:
            plt.xticks(sorted(every_size))
        plt.ylim(0, 1)
        plt.yticks([0, 0.5, 1])
        plt.xlabel("demos (mean success over seeds)")
        plot.refresh()

    def job_finished(self, job: Job, outcome: JobOutcome) -> None:
        if outcome.status == "done":
            rows = outcome.value
            where = rows[0].folder.parent if rows else "the runs folder"
            self.set_status(f"done: {len(rows)} policies; eval.json of each under {where}")
            self.app.notify(f"{len(rows)} policies trained and evaluated", title="Train")
        elif outcome.status == "cancelled":
            self.set_status(
                "cancelled: finished runs are kept, and the run in training keeps its last "
                "checkpoint (ctrl+r resumes it)"
            )
