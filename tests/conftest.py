"""Shared test setup: headless rendering must be chosen before mujoco is imported."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from tests.processes import kill_stray  # noqa: E402


@pytest.fixture(autouse=True)
def _no_stray_children():
    """A test's child processes end with the test, however it ended."""
    yield
    kill_stray()
