"""Bare ``pvp-workbench``: the app in a terminal, the help anywhere else."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import workbench.cli as cli
import workbench.tui

ROOT = Path(__file__).resolve().parents[2]


def test_without_a_terminal_it_prints_the_help(capsys) -> None:
    assert not cli.in_terminal()  # pytest captures stdout
    assert cli.main([]) == 2
    assert "usage: pvp-workbench" in capsys.readouterr().out


def test_in_a_terminal_it_opens_the_app(monkeypatch) -> None:
    opened = []
    monkeypatch.setattr(cli, "in_terminal", lambda: True)
    monkeypatch.setattr(workbench.tui, "run", lambda: opened.append(True) or 0)
    assert cli.main([]) == 0 and opened == [True]
    assert cli.main(["info", str(ROOT / "missing.hdf5")]) == 2  # a command never opens it
    assert opened == [True]


def test_help_still_works_and_mentions_the_app(capsys) -> None:
    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    assert info.value.code == 0
    assert "opens its terminal app" in capsys.readouterr().out


def test_a_bare_run_in_a_pipe_returns_at_once() -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "workbench.cli"],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=ROOT,
    )
    assert done.returncode == 2 and "usage: pvp-workbench" in done.stdout
