"""The Datasets tab: the dataset files under the working folder and a histogram of lengths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.widgets import DataTable, Static
from textual_plotext import PlotextPlot

from workbench.tui.background import off_thread
from workbench.tui.datasets_work import DatasetRow, scan
from workbench.tui.forms import fill_table, shown_path
from workbench.tui.pane import WorkPane

COLUMNS = ("file", "source", "teacher", "episodes", "length", "interv.")


class DatasetsPane(WorkPane):
    """Every dataset under the working folder; the highlighted one's length histogram."""

    BINDINGS = [Binding("ctrl+r", "refresh", "Refresh", tooltip="Scan the working folder")]

    def __init__(self) -> None:
        super().__init__("Datasets", "f4", id="datasets")
        self.rows: dict[str, DatasetRow] = {}
        self.drawn: DatasetRow | None = None

    def compose(self) -> ComposeResult:
        with Vertical():
            yield DataTable(id="datasets-table", cursor_type="row", zebra_stripes=True)
            yield PlotextPlot(id="datasets-histogram")
            yield Static("", classes="form-error")
            yield Static("", classes="status")

    def on_mount(self) -> None:
        fill_table(self.query_one("#datasets-table", DataTable), COLUMNS, [])
        self.call_after_refresh(self.action_refresh)  # after the first frame: h5py loads

    def action_refresh(self) -> None:
        """Scan the working folder again (on a thread of its own)."""
        self.set_status(f"scanning {self.app.workdir}")
        self._scan(self.app.workdir)

    @work(exclusive=True, group="datasets-scan", exit_on_error=False)
    async def _scan(self, root: Path) -> None:
        self._show(await off_thread(scan, root))  # a newer scan cancels this one's wait

    def _show(self, rows: list[DatasetRow]) -> None:
        table = self.query_one("#datasets-table", DataTable)
        highlighted = self._highlighted_key()
        root = self.app.workdir
        self.rows = {str(row.path): row for row in rows}
        cells = [
            (
                key,
                (
                    shown_path(row.path, root),
                    row.source,
                    row.teacher,
                    f"{row.episodes}" + (f" ({row.unplaced} unpl.)" if row.unplaced else ""),
                    f"{row.length_mean:.1f} ± {row.length_std:.1f}",
                    str(row.interventions),
                ),
            )
            for key, row in self.rows.items()
        ]
        fill_table(table, COLUMNS, cells, squeeze=0)
        if highlighted in self.rows:
            table.move_cursor(row=table.get_row_index(highlighted))
        count = f"{len(rows)} dataset" + ("" if len(rows) == 1 else "s")
        self.set_status(f"{count} under {root}; ctrl+r rescans")
        self._draw(self.rows.get(self._highlighted_key() or ""))

    def on_resize(self) -> None:
        # The table fits its columns to its width: again once the new width is laid out.
        if self.rows:
            self.call_after_refresh(self._show, list(self.rows.values()))

    def _highlighted_key(self) -> str | None:
        table = self.query_one("#datasets-table", DataTable)
        if table.row_count == 0:
            return None
        return table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        self._draw(self.rows.get(event.row_key.value or ""))

    def _draw(self, row: DatasetRow | None) -> None:
        self.drawn = row
        plot = self.query_one("#datasets-histogram", PlotextPlot)
        plt = plot.plt
        plt.clear_data()
        plt.clear_figure()
        if row is None or not row.lengths:
            plt.title("no placed demos" if row is not None else "no dataset selected")
        else:
            bins = max(1, min(20, len(set(row.lengths))))
            plt.hist(list(row.lengths), bins=bins)
            tallest = int(np.histogram(row.lengths, bins=bins)[0].max())
            plt.yticks(range(0, tallest + 1, max(1, tallest // 4)))
            plt.title(f"{row.path.name}: lengths of {len(row.lengths)} placed demos")
            plt.xlabel("steps")
        plot.refresh()
