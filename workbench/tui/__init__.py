"""The terminal app that bare ``pvp-workbench`` opens (Textual): see :mod:`workbench.tui.app`."""

from __future__ import annotations

from pathlib import Path


def run(workdir: Path | None = None) -> int:
    """Run the app in this terminal until the user quits; returns the exit code."""
    from workbench.tui.app import WorkbenchApp

    WorkbenchApp(workdir).run()
    return 0
