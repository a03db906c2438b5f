"""Ctrl-C in the middle of every long command: one line saying what was kept, exit code 130.

Each command runs as its own process and gets SIGINT (what Ctrl-C sends) while it works.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from pvp.dataset import DatasetWriter, open_dataset
from pvp.policy.checkpoint import META_FILE, read_meta
from pvp.words import counted
from tests.policy.conftest import write_demos
from tests.processes import default_sigint, spawn
from workbench.cli import main

ROOT = Path(__file__).resolve().parents[2]
INTERRUPTED = 130


def _episodes(path: Path) -> int:
    try:
        return open_dataset(path).num_episodes
    except Exception:  # not there yet, or held by the writer for a moment
        return 0


def _after(seconds: float) -> Callable[[], bool]:
    start = time.monotonic()
    return lambda: time.monotonic() - start > seconds


def interrupt(args: list[str], ready: Callable[[], bool], cwd: Path) -> str:
    """Start the command, send SIGINT once ``ready()``, return its one stderr line."""
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(ROOT))
    proc = spawn(
        [sys.executable, "-m", "workbench.cli", *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 600  # a guard for a busy machine, not a speed
    while not ready() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert proc.poll() is None, f"ended before it could be interrupted: {proc.stderr.read()}"
    if not ready():
        proc.kill()
        raise AssertionError(f"not ready to interrupt in 600 s: {proc.communicate()[1]}")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    err = err.strip()
    assert proc.returncode == INTERRUPTED, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "interrupted; " in err
    return err


def test_collect_keeps_its_finished_episodes(tmp_path) -> None:
    out = tmp_path / "pvp.hdf5"
    err = interrupt(
        ["collect", "--episodes", "50", "--out", str(out)], lambda: _episodes(out) >= 1, tmp_path
    )
    reader = open_dataset(out)
    assert f"{out} keeps {counted(reader.num_episodes, 'episode')}; rerun with --resume" in err
    assert reader.num_episodes >= 1
    for i in reader.indices:
        assert reader.episode(i).num_samples > 5
    assert DatasetWriter(out, reader.meta, resume=True).episodes == reader.num_episodes


def test_the_simulated_teacher_keeps_its_finished_demos(tmp_path) -> None:
    out = tmp_path / "kin.hdf5"
    args = ["teach", "--simulated", "--episodes", "50", "--out", str(out)]
    err = interrupt(args, lambda: _episodes(out) >= 1, tmp_path)
    assert f"keeps {counted(open_dataset(out).num_episodes, 'demo')};" in err


def test_quitting_the_teach_view_says_what_the_resumed_file_keeps(tmp_path) -> None:
    from teleop.start import teaching_meta
    from tests.workbench.conftest import free_port
    from workbench.cli import build_parser
    from workbench.cli.teach import pick_up_config
    from workbench.server import port_is_free

    out, port = tmp_path / "human.hdf5", free_port()
    args = ["teach", "--out", str(out), "--resume", "--port", str(port)]
    meta = teaching_meta("human", pick_up_config(build_parser().parse_args(args)))
    write_demos(out, [5, 6, 5], meta=meta)
    since: list[float] = []

    def served_a_second() -> bool:  # the view is up and the command waits for Ctrl-C
        if not since and not port_is_free("127.0.0.1", port):
            since.append(time.monotonic())
        return bool(since) and time.monotonic() - since[0] > 1.0

    err = interrupt(args, served_a_second, tmp_path)
    assert f"{out} keeps 3 demos; rerun with --resume" in err


def test_ablate_says_nothing_was_written(tmp_path) -> None:
    out = tmp_path / "abl"
    err = interrupt(
        ["ablate", "robustness", "--episodes", "50", "--out", str(out)], _after(8), tmp_path
    )
    assert f"nothing was written to {out}" in err
    assert not out.exists()


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> tuple[Path, Path]:
    """A dataset and a policy trained on it for a few steps (the ci preset)."""
    folder = tmp_path_factory.mktemp("policy")
    data = write_demos(folder / "small.hdf5", [6, 5, 7, 6])
    run = folder / "run"
    argv = ["train", "--data", str(data), "--demos", "2", "--preset", "ci", "--steps", "2"]
    assert main([*argv, "--out", str(run)]) == 0
    return data, run


def test_train_says_which_checkpoint_it_kept(small_run, tmp_path) -> None:
    data, _ = small_run
    run = tmp_path / "long"
    args = ["train", "--data", str(data), "--demos", "2", "--preset", "ci", "--steps", "100000"]
    # Ctrl-C once the first checkpoint is on disk, however long the imports took.
    err = interrupt([*args, "--out", str(run)], lambda: (run / META_FILE).is_file(), tmp_path)
    step = read_meta(run).step
    assert step > 0
    assert f"the checkpoint at step {step} is kept in {run} (rerun to resume)" in err


def test_eval_says_what_it_left(small_run, tmp_path) -> None:
    _, run = small_run
    out = tmp_path / "eval.json"
    args = ["eval", "--ckpt", str(run), "--rollouts", "50", "--out", str(out)]
    err = interrupt(args, _after(12), tmp_path)
    assert f"{out} is left as it was" in err
    assert not out.exists()


CTRL_C_DURING_IMPORTS = """
import builtins, os, signal, sys
real_import = builtins.__import__
def importing(name, *args, **kwargs):
    if name == "workbench.cli" and kwargs.get("fromlist", args[2] if len(args) > 2 else None):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C while the sub-commands are imported
    return real_import(name, *args, **kwargs)
builtins.__import__ = importing
sys.argv = ["pvp-workbench", "collect", "--episodes", "1", "--out", "never.hdf5"]
import runpy
runpy.run_module("workbench.cli", run_name="__main__")
"""


def _python(script: str, cwd: Path) -> subprocess.CompletedProcess:
    """Run ``script`` in a fresh interpreter that imports this checkout."""
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-c", script],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=default_sigint,
    )


def test_ctrl_c_while_starting_is_one_line_too(tmp_path) -> None:
    proc = _python(CTRL_C_DURING_IMPORTS, tmp_path)
    assert proc.returncode == INTERRUPTED, proc.stderr
    assert proc.stderr.strip() == "pvp-workbench: interrupted while starting; nothing was written"
    assert not (tmp_path / "never.hdf5").exists()


CTRL_C_WHILE_THE_PARSER_IS_BUILT = """
import os, signal, sys
import workbench.cli as cli
real_build = cli.build_parser
def building():
    os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C a second in, after the imports
    return real_build()
cli.build_parser = building
sys.exit(cli.main(["collect", "--episodes", "1", "--out", "never.hdf5"]))
"""


def test_ctrl_c_while_the_parser_is_built_is_one_line(tmp_path) -> None:
    proc = _python(CTRL_C_WHILE_THE_PARSER_IS_BUILT, tmp_path)
    assert proc.returncode == INTERRUPTED, proc.stderr
    assert proc.stderr.strip() == "pvp-workbench: interrupted while starting; nothing was written"
    assert not (tmp_path / "never.hdf5").exists()


def test_the_command_line_imports_from_a_thread_too(tmp_path) -> None:
    # Only the main thread may set a signal handler; the start-up one must not be tried elsewhere.
    script = (
        "import threading\n"
        "errors = []\n"
        "def load():\n"
        "    try:\n"
        "        import workbench.cli\n"
        "    except BaseException as exc:\n"
        "        errors.append(repr(exc))\n"
        "t = threading.Thread(target=load)\n"
        "t.start()\n"
        "t.join()\n"
        "assert not errors, errors\n"
    )
    proc = _python(script, tmp_path)
    assert proc.returncode == 0, proc.stderr


INTERRUPTED_INSIDE_A_STRING_EVAL = """
import sys
import workbench.cli.info as info

def interrupted_inside_a_string_eval(args):
    eval("(_ for _ in ()).throw(KeyboardInterrupt())")  # as a namedtuple being made

info.run = interrupted_inside_a_string_eval
from workbench.cli import main
sys.exit(main(["info", "any.hdf5"]))
"""


def test_an_interrupt_inside_a_string_eval_still_exits_130_under_python_m(tmp_path) -> None:
    # Python 3.11 would end such a `python -m` process by SIGINT (returncode -2), after the
    # one-line report: train was seen so when Ctrl-C landed in a namedtuple's making.
    (tmp_path / "interrupted_in_eval.py").write_text(INTERRUPTED_INSIDE_A_STRING_EVAL)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run(
        [sys.executable, "-m", "interrupted_in_eval"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == INTERRUPTED, done.stderr
    assert done.stderr.strip() == "pvp-workbench info: interrupted; nothing was written"
