"""Reading the app's forms: every field parsed and checked before any work starts.

Parsing is separate from the widgets so each rule is tested on its own. A bad field raises
:class:`FieldError`, which names the field; the form marks that input and shows the message.
"""

from __future__ import annotations

import re
from pathlib import Path

from rich.cells import cell_len
from textual.containers import Horizontal
from textual.widget import Widget
from textual.widgets import Checkbox, DataTable, Input, Label, Select

from pvp.errors import ConfigError, OutputError


class FieldError(ConfigError):
    """A form field holds a value that cannot be used.

    Attributes:
        field: The id of the input to mark.
    """

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


def parse_int(field: str, text: str, label: str, lo: int, hi: int) -> int:
    """An integer in ``[lo, hi]`` from a text field.

    Raises:
        FieldError: Not an integer, or out of range.
    """
    text = text.strip()
    try:
        value = int(text)
    except ValueError:
        raise FieldError(field, f"{label} must be a whole number, got {text!r}") from None
    if not lo <= value <= hi:
        if lo == 1:
            raise FieldError(field, f"{label} must be a positive integer up to {hi}, got {value}")
        raise FieldError(field, f"{label} must be in [{lo}, {hi}], got {value}")
    return value


def parse_sizes(field: str, text: str, label: str = "sizes", hi: int = 100_000) -> tuple[int, ...]:
    """Distinct positive integers separated by commas ("8,16,32"), in increasing order.

    Raises:
        FieldError: Empty, a part that is not a positive integer, or a repeated size.
    """
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if not parts:
        raise FieldError(field, f"{label}: give one or more sizes separated by commas, e.g. 8,16")
    sizes = []
    for part in parts:
        if not part.isdigit() or not 1 <= int(part) <= hi:
            raise FieldError(
                field, f"{label}: {part!r} is not a positive integer up to {hi} (e.g. 8,16,32)"
            )
        sizes.append(int(part))
    if len(set(sizes)) != len(sizes):
        raise FieldError(field, f"{label}: each size once, got {text.strip()!r}")
    return tuple(sorted(sizes))


def parse_path(field: str, text: str, label: str, root: Path, suffix: str = "") -> Path:
    """A path from a text field, relative to ``root`` unless absolute.

    Args:
        field: Input id.
        text: The field's text.
        label: Name of the field in the message.
        root: The app's working folder.
        suffix: Required file ending (".hdf5"), or "" for a folder.

    Raises:
        FieldError: Empty, or without the required ending.
    """
    text = text.strip()
    if not text:
        raise FieldError(field, f"{label} is empty; give a path")
    path = Path(text).expanduser()
    if suffix and path.suffix != suffix:
        raise FieldError(field, f"{label} must end in {suffix}, got {text!r}")
    return path if path.is_absolute() else root / path


def field_words(message: str, fields: dict[str, str], ticks: tuple[str, ...] = ()) -> str:
    """A library message as a form shows it: the command's options named by the form's fields,
    since the form has no options to pass ("pass another --port" becomes "give another Port",
    "rerun with --resume" for a tick box "tick Resume").

    Args:
        message: The message, written for the command line.
        fields: Each option the message may name (``--port``) and its field's label.
        ticks: The options among ``fields`` that are tick boxes in the form.
    """
    for option, label in fields.items():
        name = rf"{re.escape(option)}(?![\w-])"  # --seed, not the start of --seeds
        if option in ticks:
            message = re.sub(rf"\b(?:pass|rerun with) {name}", f"tick {label}", message)
        message = re.sub(rf"\bpass another {name}", f"give another {label}", message)
        message = re.sub(name, label, message)
    return message


def shown_path(path: Path, root: Path) -> str:
    """``path`` as a form shows it: relative to the working folder when inside it."""
    try:
        return str(Path(path).relative_to(root))
    except ValueError:
        return str(path)


def field_row(label: str, widget: Widget) -> Horizontal:
    """One line of a form: a fixed-width label and its input."""
    return Horizontal(Label(label, classes="field-label"), widget, classes="field-row")


def text_input(field: str, value: str, placeholder: str = "") -> Input:
    """A one-line text input as every form uses it."""
    return Input(value, placeholder=placeholder, id=field, compact=True, select_on_focus=False)


def choice_field(field: str, values: tuple[str, ...], value: str) -> Select:
    """A compact one-line choice list of ``values``."""
    return Select([(v, v) for v in values], value=value, allow_blank=False, compact=True, id=field)


def check_dataset_out(field: str, path: Path, resume: bool) -> None:
    """Refuse a dataset path that is a folder, an existing file unless resuming it, or a file
    whose folder cannot be made or written.

    Raises:
        FieldError: With the fix in its message.
    """
    if path.is_dir():
        raise FieldError(field, f"{path} is a folder; give a file such as data/demos.hdf5")
    if path.exists() and not resume:
        raise FieldError(
            field, f"{path} already exists; tick Resume to append to it or choose another file"
        )
    existing = next(folder for folder in path.parents if folder.exists())
    if not existing.is_dir():
        raise FieldError(
            field, f"{existing} is a file, not a folder; give a file such as data/demos.hdf5"
        )
    check_folder_out(field, path.parent, "Out's folder")


def check_folder_out(field: str, folder: Path, label: str = "Out") -> None:
    """Refuse, creating nothing, a folder that cannot be made or written (checked by making
    and removing one in it, as the commands check ``--out``).

    Raises:
        FieldError: On ``field``, the message naming the field by ``label``.
    """
    from workbench.output import check_writable_dir

    try:
        check_writable_dir(folder, option=label)
    except OutputError as exc:
        raise FieldError(field, str(exc)) from None


def make_parent(field: str, path: Path) -> None:
    """Make the folder a file will be written in.

    The form's check passed moments before, but the folder can still fail to be made (taken
    by a file, a disk gone read-only since): that is the field's error, not a crash.

    Raises:
        FieldError: On ``field``, naming the folder and why.
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FieldError(field, f"cannot create {path.parent}: {exc.strerror or exc}") from None


class Tick(Checkbox):
    """A compact checkbox whose box is empty when off (Textual's shows an X either way)."""

    @property
    def BUTTON_INNER(self) -> str:  # noqa: D401 - overrides the class attribute
        return "X" if self.value else " "

    def __init__(self, label: str, value: bool, id: str) -> None:
        super().__init__(label, value, compact=True, id=id)


def fill_table(
    table: DataTable,
    columns: tuple[str, ...],
    rows: list[tuple[str, tuple]],
    squeeze: int | None = None,
) -> None:
    """Replace a table's columns and rows; each column as wide as its widest cell.

    Widths are set here, not measured by the table later: a table left to measure on its idle
    turn can draw its first rows at the header's width and keep them so.

    Args:
        table: The table.
        columns: Column labels.
        rows: (key, cells) per row, cells as str or rich Text.
        squeeze: The column that gives way when the table is wider than its widget: its
            texts lose their starts to an ellipsis (a path keeps its file name), down to its
            label's width, so that every other column shows whole. None: none gives way.
    """
    widths = [cell_len(label) for label in columns]
    for _key, cells in rows:
        widths = [max(w, cell_len(str(c))) for w, c in zip(widths, cells, strict=True)]
    room = table.scrollable_content_region.width
    excess = sum(w + 2 * table.cell_padding for w in widths) - room
    if squeeze is not None and room > 0 and excess > 0:
        widths[squeeze] = max(cell_len(columns[squeeze]), widths[squeeze] - excess)
        rows = [
            (
                key,
                (
                    *cells[:squeeze],
                    _tail(str(cells[squeeze]), widths[squeeze]),
                    *cells[squeeze + 1 :],
                ),
            )
            for key, cells in rows
        ]
    table.clear(columns=True)
    for label, width in zip(columns, widths, strict=True):
        table.add_column(label, width=width, key=label)
    for key, cells in rows:
        table.add_row(*cells, key=key)


def _tail(text: str, width: int) -> str:
    """``text`` in ``width`` cells: its end, after an ellipsis, when it is longer."""
    if cell_len(text) <= width:
        return text
    return "…" + text[len(text) - (width - 1) :]
