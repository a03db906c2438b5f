"""Driving the terminal app with Textual's pilot: helpers shared by its tests."""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any

import pytest
from textual.pilot import Pilot
from textual.widgets import Input, Static

import pvp  # noqa: F401  (MUJOCO_GL before mujoco)
from workbench.tui.app import WorkbenchApp

GUARD_SECONDS = 180.0  # a hung job fails the test instead of hanging the suite


def drive(test: Callable[..., Coroutine[Any, Any, None]]) -> Callable[..., None]:
    """Run an async test body on a fresh event loop (the suite has no asyncio plugin)."""

    @functools.wraps(test)
    def run(*args: Any, **kwargs: Any) -> None:
        asyncio.run(test(*args, **kwargs))

    return run


async def wait_until(pilot: Pilot, done: Callable[[], bool], what: str) -> None:
    """Let the app run until ``done()`` holds (fails after a generous guard, never on speed)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + GUARD_SECONDS
    while not done():
        if loop.time() > deadline:
            raise AssertionError(f"gave up waiting for {what}")
        await pilot.pause(0.05)


async def wait_for_job(pilot: Pilot, pane_id: str) -> None:
    """Wait until the tab ``pane_id`` runs no job."""
    pane = pilot.app.query_one(f"#{pane_id}")
    await wait_until(pilot, lambda: pane.job is None, f"the {pane_id} job to end")
    await pilot.pause()


def fill(app: WorkbenchApp, values: dict[str, str]) -> None:
    """Type values into inputs by id."""
    for field, value in values.items():
        app.query_one(f"#{field}", Input).value = value


def text_of(app: WorkbenchApp, selector: str) -> str:
    """The plain text a Static shows."""
    return str(app.query_one(selector, Static).render())


def messages(app: WorkbenchApp) -> list[tuple[str, str]]:
    """(severity, message) of every notification shown so far."""
    return [(n.severity, n.message) for n in app._notifications]


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    """An empty working folder for the app."""
    folder = tmp_path / "work"
    folder.mkdir()
    return folder
