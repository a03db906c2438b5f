"""Ctrl-C during a comparison: it says what was kept and exits 130."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.processes import spawn


def test_ctrl_c_says_what_was_kept(tmp_path: Path):
    out = tmp_path / "report"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    proc = spawn(
        [sys.executable, "-m", "workbench.cli", "compare", "--preset", "ci", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,  # its own process group, as a terminal's Ctrl-C reaches it
    )
    for _ in range(600):
        if (out / "study.json").exists() or proc.poll() is not None:
            break
        time.sleep(0.1)
    assert (out / "study.json").exists(), proc.communicate()
    time.sleep(1.0)  # collection under way in the workers
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert f"0 finished runs and the collected data are kept in {out}" in stdout
    assert "Traceback" not in stderr
