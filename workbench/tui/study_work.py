"""The Train and Compare tabs' work: a study of :mod:`analysis.sweep` on the local pool.

The job runs :func:`analysis.sweep.check_study` and then :func:`analysis.sweep.run_study`, as
``pvp-workbench compare`` does, and passes the engine's progress and each finished run's
record to its tab. A cancel ends the pool's worker processes at once (what ``compare`` does
on Ctrl-C): finished runs keep their results, a run cut short keeps its last checkpoint, and
results.json and report.md are written only by a study that finished, each in one piece.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from analysis.settings import StudySettings
from pvp.words import counted
from workbench.tui.jobs import Job, JobCancelled

if TYPE_CHECKING:
    from analysis.results import StudyResults
    from analysis.runs import RunRecord

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class StudyRequest:
    """A study and where it runs.

    Attributes:
        settings: What the study is.
        out: Its output folder.
        workers: Local worker processes.
    """

    settings: StudySettings
    out: Path
    workers: int


@dataclass(frozen=True)
class StudyProgress:
    """The engine's progress: units of work done of the total, and what runs now."""

    what: str
    done: int
    total: int


@dataclass(frozen=True)
class RunRecorded:
    """A run finished (or was reused); ``record`` is its entry in results.json."""

    record: RunRecord


@dataclass(frozen=True)
class StudyDone:
    """A finished study.

    Attributes:
        results: The contents of results.json.
        report: The report's path.
        seconds: Wall time.
        reused: Runs reused from an earlier invocation.
    """

    results: StudyResults
    report: Path
    seconds: float
    reused: int


WORKERS_LOG = "workers.log"  # what the worker processes print, kept off the app's screen


def start_resource_tracker() -> None:
    """Start multiprocessing's resource tracker with the process's own stderr.

    Textual stands in for ``sys.stderr`` with an object whose file descriptor is -1, which
    the tracker's spawn refuses; once started, every later pool shares this tracker.
    """
    from multiprocessing import resource_tracker

    with contextlib.redirect_stderr(sys.__stderr__):
        resource_tracker.ensure_running()


def _abort_in_background(executor) -> None:
    # The pool's abort joins its processes: off the cancelling (UI) thread.
    threading.Thread(target=executor.abort, name="stop study workers", daemon=True).start()


def run_study_job(job: Job, request: StudyRequest) -> StudyDone:
    """Run the study; a cancel stops its worker processes and keeps what finished.

    Raises:
        JobCancelled: The job was cancelled.
        PvpError: The study's own errors (a bad output folder, a worker that died).
    """
    from analysis.sweep import REPORT_FILE, check_study, run_study
    from pvp.errors import OutputError
    from pvp.executor import LocalPool

    settings, out = request.settings, request.out
    check_study(settings, out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # the form checked it, but the disk can change before the job runs
        raise OutputError(f"cannot create {out}: {exc.strerror or exc}") from None
    start_resource_tracker()
    executor = LocalPool(request.workers, output=str(out / WORKERS_LOG))
    job.on_cancel(lambda: _abort_in_background(executor))
    try:
        outcome = run_study(
            settings,
            out,
            executor,
            on_progress=lambda what, done, total: job.report(StudyProgress(what, done, total)),
            executor_name=f"a local process pool ({counted(request.workers, 'worker')})",
            on_run=lambda record: job.report(RunRecorded(record)),
        )
    except Exception:
        if job.cancelled:  # the pool's workers were ended under it
            raise JobCancelled(job.title) from None
        raise
    finally:
        if job.cancelled:
            executor.abort()
        else:
            executor.close()
    timing = outcome.timing
    return StudyDone(outcome.results, out / REPORT_FILE, timing.seconds.total, timing.cached_runs)


@dataclass(frozen=True)
class StoredStudy:
    """What an output folder holds of a study.

    Attributes:
        study: The study's kind (``compare``, ``sizes``...).
        arms: Its arms' labels, in report order.
        records: Its finished runs' records.
        finished: Whether results.json is there (else the runs of an interrupted study).
        settings: Its settings as stored (:meth:`analysis.settings.StudySettings.to_json`).
    """

    study: str
    arms: tuple[str, ...]
    records: tuple[RunRecord, ...]
    finished: bool
    settings: dict[str, Any]


def stored_study(out: Path) -> StoredStudy | None:
    """The study in ``out``: results.json if written, else the runs an interrupted one kept
    (named by its study.json); None if the folder holds no study."""
    import json

    from analysis.results import read_results
    from analysis.sweep import SETTINGS_FILE, finished_records

    results = read_results(out)
    if results is not None:
        settings, records, finished = results.settings.to_json(), results.runs, True
    else:
        try:
            settings = json.loads((Path(out) / SETTINGS_FILE).read_text())
        except (OSError, ValueError):
            return None
        records, finished = finished_records(out), False
    try:
        arms = tuple(str(a["label"]) for a in settings["arms"])
        return StoredStudy(str(settings["study"]), arms, tuple(records), finished, settings)
    except (KeyError, TypeError):
        log.info("%s: not a study's settings, left out", out)
        return None
