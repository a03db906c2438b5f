"""Jobs: every way a job ends becomes an outcome; a cancel takes effect at the next report."""

from __future__ import annotations

import logging

import pytest

from pvp.errors import DatasetError
from workbench.tui.jobs import Job, JobCancelled, run_job


def test_a_finished_job_returns_its_value_and_reports_every_update() -> None:
    seen = []
    job = Job("count", on_report=seen.append)

    def work(j: Job) -> int:
        for i in range(3):
            j.report(i)
        return 42

    outcome = run_job(job, work)
    assert (outcome.status, outcome.value, outcome.message) == ("done", 42, "")
    assert seen == [0, 1, 2]


def test_cancel_stops_the_work_at_its_next_report_and_unwinds_it() -> None:
    job = Job("count")
    steps, cleaned = [], []

    def work(j: Job) -> None:
        try:
            for i in range(100):
                steps.append(i)
                if i == 2:
                    j.cancel()
                j.report(i)
        finally:
            cleaned.append(True)

    assert run_job(job, work).status == "cancelled"
    assert steps == [0, 1, 2] and cleaned == [True]
    with pytest.raises(JobCancelled):
        job.check()


def test_a_user_error_fails_with_its_message() -> None:
    def work(_j: Job) -> None:
        raise DatasetError("x.hdf5 is not a pvp-workbench dataset: no such file")

    outcome = run_job(Job("read"), work)
    assert outcome.status == "failed"
    assert outcome.message == "x.hdf5 is not a pvp-workbench dataset: no such file"


def test_a_fault_fails_in_one_line_and_logs_its_traceback(caplog) -> None:
    def work(_j: Job) -> None:
        raise ZeroDivisionError("division by zero")

    with caplog.at_level(logging.ERROR, logger="workbench.tui.jobs"):
        outcome = run_job(Job("divide"), work)
    assert outcome.status == "failed" and outcome.message == "ZeroDivisionError: division by zero"
    assert caplog.records[0].exc_info is not None


def test_a_cancel_hook_runs_once_on_cancel_or_at_once_if_already_cancelled() -> None:
    job = Job("wait")
    calls = []
    job.on_cancel(lambda: calls.append("first"))
    assert calls == []
    job.cancel()
    job.cancel()
    assert calls == ["first"]
    job.on_cancel(lambda: calls.append("late"))
    assert calls == ["first", "late"]
