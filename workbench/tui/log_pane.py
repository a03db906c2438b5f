"""The log pane: what the library logs, from any thread, at the bottom of the app."""

from __future__ import annotations

import logging
import time

from rich.text import Text
from textual.message import Message
from textual.widgets import RichLog

LOGGERS = ("pvp", "teleop", "workbench", "analysis", "py.warnings")
"""The loggers whose INFO records the pane shows (every other logger: WARNING and up)."""

_STYLES = {logging.WARNING: "yellow", logging.ERROR: "bold red", logging.CRITICAL: "bold red"}


class LogPane(RichLog):
    """A scrolling log that never takes the focus (so the tab's keys stay active)."""

    can_focus = False
    ALLOW_MAXIMIZE = True  # through the app's "Log: maximize" command: it never has the focus

    class Line(Message):
        """One formatted record, posted by :class:`PaneHandler`."""

        def __init__(self, text: str, levelno: int) -> None:
            super().__init__()
            self.text = text
            self.levelno = levelno

    def __init__(self, id: str = "log") -> None:
        super().__init__(id=id, wrap=True, markup=False, max_lines=2000)

    def on_log_pane_line(self, message: Line) -> None:
        self.write(Text(message.text, style=_STYLES.get(message.levelno, "")))


class PaneHandler(logging.Handler):
    """Sends log records to a :class:`LogPane`; safe to call from any thread."""

    def __init__(self, pane: LogPane) -> None:
        super().__init__(logging.INFO)
        self.pane = pane

    def emit(self, record: logging.LogRecord) -> None:
        try:
            stamp = time.strftime("%H:%M:%S", time.localtime(record.created))
            text = f"{stamp} {record.levelname.lower():7} {record.name}: {record.getMessage()}"
            if record.exc_info:
                text += "\n" + logging.Formatter().formatException(record.exc_info)
            self.pane.post_message(LogPane.Line(text, record.levelno))
        except Exception:  # noqa: BLE001 - logging must never raise into the caller
            self.handleError(record)


class LogCapture:
    """Routes logging to a pane while the app runs, and puts everything back afterwards.

    Other handlers on the root logger write to the terminal the app draws on, so they are
    detached for the app's lifetime; warnings are captured into logging.
    """

    def __init__(self, pane: LogPane) -> None:
        self.handler = PaneHandler(pane)
        self._saved: list[logging.Handler] = []
        self._levels: dict[str, int] = {}
        self._root_level = logging.WARNING

    def start(self) -> None:
        """Attach the pane's handler."""
        root = logging.getLogger()
        self._saved = list(root.handlers)
        self._root_level = root.level
        for handler in self._saved:
            root.removeHandler(handler)
        root.addHandler(self.handler)
        root.setLevel(logging.WARNING)
        for name in LOGGERS:
            logger = logging.getLogger(name)
            self._levels[name] = logger.level
            logger.setLevel(logging.INFO)
        logging.captureWarnings(True)

    def stop(self) -> None:
        """Detach it and restore the handlers and levels found at :meth:`start`."""
        logging.captureWarnings(False)
        root = logging.getLogger()
        root.removeHandler(self.handler)
        for handler in self._saved:
            root.addHandler(handler)
        root.setLevel(self._root_level)
        for name, level in self._levels.items():
            logging.getLogger(name).setLevel(level)
