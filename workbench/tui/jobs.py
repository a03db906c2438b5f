"""Long work off the UI thread: a job is a function that runs on a worker thread.

A job's function takes its :class:`Job` and calls :meth:`Job.report` between units of work
(a collection cycle, a training report, a rollout). Reporting is where cancellation takes
effect: once :meth:`Job.cancel` was called, the next report raises :class:`JobCancelled`, so
the library function unwinds through its own ``finally`` blocks and leaves its files as they
were after the last finished unit. Work that waits on something other than its own reports
(worker processes) registers :meth:`Job.on_cancel` to cut that wait short. :func:`run_job`
turns every way a job can end into a :class:`JobOutcome`, so no exception ever reaches the
UI's event loop.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from pvp.errors import PvpError

log = logging.getLogger(__name__)

JobStatus = Literal["done", "cancelled", "failed"]


class JobCancelled(Exception):
    """Raised inside a job's thread at its next report after :meth:`Job.cancel`."""


@dataclass(frozen=True)
class JobOutcome:
    """How a job ended.

    Attributes:
        status: ``"done"``, ``"cancelled"`` or ``"failed"``.
        value: What the job's function returned (None unless done).
        message: One line for the user: empty when done, the error when failed.
    """

    status: JobStatus
    value: Any = None
    message: str = ""


class Job:
    """A cancellable unit of long work with a progress channel to the UI.

    Args:
        title: What the job does, in a few words ("collect 32 episodes").
        on_report: Called (on the job's thread) with every progress update; it must be
            thread-safe, e.g. post a message to a widget.
    """

    def __init__(self, title: str, on_report: Callable[[Any], None] | None = None) -> None:
        self.title = title
        self.stop = threading.Event()
        self._on_report = on_report
        self._lock = threading.Lock()
        self._cancel_hooks: list[Callable[[], None]] = []

    def cancel(self) -> None:
        """Ask the job to stop at its next report (it finishes the unit it is in), and run
        its cancel hooks once."""
        with self._lock:
            if self.stop.is_set():
                return
            self.stop.set()
            hooks, self._cancel_hooks = self._cancel_hooks, []
        for hook in hooks:
            hook()

    def on_cancel(self, hook: Callable[[], None]) -> None:
        """Call ``hook`` when the job is cancelled (at once if it already was).

        The hook runs on the cancelling thread, often the UI's, so it must return at once.
        """
        with self._lock:
            if not self.stop.is_set():
                self._cancel_hooks.append(hook)
                return
        hook()

    @property
    def cancelled(self) -> bool:
        """Whether :meth:`cancel` was called."""
        return self.stop.is_set()

    def check(self) -> None:
        """Raise :class:`JobCancelled` if the job was cancelled."""
        if self.stop.is_set():
            raise JobCancelled(self.title)

    def report(self, update: Any) -> None:
        """Pass ``update`` to the UI, then stop here if the job was cancelled."""
        if self._on_report is not None:
            self._on_report(update)
        self.check()


def run_job(job: Job, work: Callable[[Job], Any]) -> JobOutcome:
    """Run ``work(job)`` and say how it ended; never raises.

    A :class:`~pvp.errors.PvpError` is the user's to fix and becomes its one-line message; any
    other exception is a fault, logged with its traceback and summarised in one line.
    """
    try:
        value = work(job)
    except JobCancelled:
        return JobOutcome("cancelled")
    except PvpError as exc:
        return JobOutcome("failed", message=str(exc))
    except Exception as exc:  # noqa: BLE001 - a fault in a job must not end the app
        log.exception("%s failed", job.title)
        return JobOutcome("failed", message=f"{type(exc).__name__}: {exc}")
    return JobOutcome("done", value)
