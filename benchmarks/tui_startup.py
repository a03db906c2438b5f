"""Time to the terminal app's first screen, against a bare Textual app's, in the same run.

Each start is a fresh interpreter on a pseudo-terminal of 80x24, as ``pvp-workbench`` in a
terminal is: the time runs from the spawn to the app's Ready event (its first frame drawn).
The baseline is a Textual app of a header, one line of text and a footer, started the same
way; the two alternate, so a busy neighbour slows both alike. Both are killed at Ready (the
workbench's background loads, the scene's objects and the datasets, go on after it).

    python benchmarks/tui_startup.py [--starts 5]
"""

from __future__ import annotations

import argparse
import fcntl
import os
import pty
import select
import statistics
import struct
import subprocess
import sys
import tempfile
import termios
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Each child writes time.monotonic() (one clock for every process) at Ready to the pipe its
# parent names, then ends at once.
READY = """
import os, time
def ready(self):
    os.write(int(os.environ["READY_FD"]), repr(time.monotonic()).encode())
    os._exit(0)
"""

BARE = (
    READY
    + """
from textual.app import App
from textual.widgets import Footer, Header, Static
class Bare(App):
    def compose(self):
        yield Header()
        yield Static("a bare Textual app")
        yield Footer()
    on_ready = ready
Bare().run()
"""
)

WORKBENCH = (
    READY
    + """
import sys
from workbench.tui.app import WorkbenchApp
class Timed(WorkbenchApp):
    on_ready = ready
Timed(sys.argv[1]).run()
"""
)


def _drain(fd: int, until: float) -> None:
    """Read what the app draws (a full pty would block it) until ``until`` or EOF."""
    while time.monotonic() < until:
        ready, _, _ = select.select([fd], [], [], 0.05)
        if ready:
            try:
                if not os.read(fd, 65536):
                    return
            except OSError:  # the child closed its side
                return


def first_screen(script: str, workdir: Path, timeout_s: float = 120.0) -> float:
    """Seconds from the spawn of ``script`` to its app's Ready event."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    read_end, write_end = os.pipe()
    env = dict(os.environ, TERM="xterm-256color", PYTHONPATH=str(ROOT), MUJOCO_GL="egl")
    env["READY_FD"] = str(write_end)
    start = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-c", script, str(workdir)],
        stdin=slave,
        stdout=slave,
        stderr=slave,
        pass_fds=(write_end,),
        env=env,
        cwd=workdir,
    )
    os.close(slave)
    os.close(write_end)
    try:
        stamp = b""
        deadline = start + timeout_s
        while not stamp and time.monotonic() < deadline:
            _drain(master, time.monotonic() + 0.05)
            ready, _, _ = select.select([read_end], [], [], 0)
            if ready:
                stamp = os.read(read_end, 64)
        if not stamp:
            raise RuntimeError(f"no first screen within {timeout_s:.0f} s")
        return float(stamp.decode()) - start
    finally:
        proc.kill()
        proc.wait()
        os.close(master)
        os.close(read_end)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=5, help="starts of each app")
    args = parser.parse_args()
    bare, workbench = [], []
    with tempfile.TemporaryDirectory() as scratch:  # an empty working folder
        workdir = Path(scratch)
        first_screen(BARE, workdir)  # warm the file cache for both
        first_screen(WORKBENCH, workdir)
        for _ in range(args.starts):
            bare.append(first_screen(BARE, workdir))
            workbench.append(first_screen(WORKBENCH, workdir))
    b, w = statistics.median(bare), statistics.median(workbench)
    for name, times, median in (("bare Textual app", bare, b), ("pvp-workbench app", workbench, w)):
        each = ", ".join(f"{t:.2f}" for t in times)
        print(f"{name:18} first screen: median {median:.2f} s ({each})")
    print(f"ratio {w / b:.2f}x the bare app; {w - b:.2f} s more (target: first screen within 2 s)")


if __name__ == "__main__":
    main()
