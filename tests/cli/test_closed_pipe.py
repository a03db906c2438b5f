"""A reader that stops early (``pvp-workbench info FILE | head -1``) ends the command quietly."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from tests.policy.conftest import write_demos

ROOT = Path(__file__).resolve().parents[2]


def test_a_closed_stdout_ends_info_without_a_traceback(tmp_path: Path) -> None:
    data = write_demos(tmp_path / "demos.hdf5", [6, 5, 7])
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the command prints its first line
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run(
        [sys.executable, "-m", "workbench.cli", "info", str(data)],
        stdout=write,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        timeout=120,
    )
    os.close(write)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.strip() == ""
    assert proc.returncode == 128 + signal.SIGPIPE
