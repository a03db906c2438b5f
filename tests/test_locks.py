"""One writer per output: a second writer of a dataset is refused in one line, and the file
is left as it was; a writer that dies lets go of its lock."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from pvp.dataset import DatasetWriter, open_dataset
from pvp.errors import OutputError
from pvp.locks import dataset_lock_file
from tests.policy.conftest import write_demos
from tests.processes import spawn
from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]

HOLD = """
import sys
from pvp.locks import OutputLock
lock = OutputLock(sys.argv[1], "it")
print("held", flush=True)
sys.stdin.read()
"""


def hold_lock(lock_file: Path) -> subprocess.Popen:
    """A child process that holds ``lock_file``'s lock until its stdin closes."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = spawn(
        [sys.executable, "-c", HOLD, str(lock_file)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        env=env,
        text=True,
    )
    assert proc.stdout.readline().strip() == "held"
    return proc


def _state(path: Path) -> tuple[bytes, int]:
    return path.read_bytes(), path.stat().st_mtime_ns


def test_a_second_writer_in_another_process_is_refused_and_changes_nothing(tmp_path):
    path = write_demos(tmp_path / "d.hdf5", [5, 6])
    meta = open_dataset(path).meta
    holder = hold_lock(dataset_lock_file(path))
    before = _state(path)
    with pytest.raises(OutputError) as info:
        DatasetWriter(path, meta, resume=True)
    message = str(info.value)
    assert f"{path} is being written by another run (process {holder.pid})" in message
    assert "\n" not in message
    assert _state(path) == before
    holder.stdin.close()
    assert holder.wait(timeout=30) == 0
    with DatasetWriter(path, meta, resume=True) as writer:
        assert writer.episodes == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.hdf5"]  # no lock file left


def test_a_writer_killed_by_sigkill_lets_go_of_the_file(tmp_path):
    path = write_demos(tmp_path / "d.hdf5", [5])
    holder = hold_lock(dataset_lock_file(path))
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait(timeout=30)
    with DatasetWriter(path, open_dataset(path).meta, resume=True) as writer:
        assert writer.episodes == 1


def test_two_writers_in_one_process_are_one_too_many(tmp_path):
    path = write_demos(tmp_path / "d.hdf5", [5])
    meta = open_dataset(path).meta
    first = DatasetWriter(path, meta, resume=True)
    with pytest.raises(OutputError, match="is being written by another run"):
        DatasetWriter(path, meta, resume=True)
    first.close()
    with pytest.raises(RuntimeError, match="is closed"):
        first.add_intervention()
    assert DatasetWriter(path, meta, resume=True).add_intervention() == 1


def test_a_new_file_is_locked_from_its_creation(tmp_path):
    path = tmp_path / "new" / "d.hdf5"
    meta = open_dataset(write_demos(tmp_path / "other.hdf5", [5])).meta
    with DatasetWriter(path, meta) as writer:
        with pytest.raises(OutputError, match="is being written by another run"):
            DatasetWriter(path, meta, resume=True)
        assert writer.add_intervention() == 1
    assert sorted(p.name for p in path.parent.iterdir()) == ["d.hdf5"]


def test_a_refused_writer_leaves_no_folder_it_made(tmp_path, monkeypatch):
    from pvp.dataset import disk

    path = tmp_path / "a" / "b" / "d.hdf5"
    meta = open_dataset(write_demos(tmp_path / "other.hdf5", [5])).meta
    monkeypatch.setattr(disk, "free_bytes", lambda _path: 0)  # no room for a new file
    with pytest.raises(OutputError, match="no space for a new dataset"):
        DatasetWriter(path, meta)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.hdf5"]


def test_collect_resume_of_a_file_being_written_is_refused_in_one_line(tmp_path, capsys):
    path = write_demos(tmp_path / "d.hdf5", [5, 6])
    holder = hold_lock(dataset_lock_file(path))
    before = _state(path)
    args = ["collect", "--episodes", "16", "--out", str(path), "--workers", "1", "--resume"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is being written by another run" in err, err
    assert _state(path) == before
    holder.stdin.close()


@pytest.mark.parametrize("simulated", [False, True], ids=["view", "simulated"])
def test_teach_of_a_file_being_written_is_refused_in_one_line(tmp_path, capsys, simulated):
    path = write_demos(tmp_path / "kin.hdf5", [5], source="kinesthetic")
    holder = hold_lock(dataset_lock_file(path))
    before = _state(path)
    flags = ["--simulated", "--episodes", "2", "--workers", "1"] if simulated else []
    assert main(["teach", "--out", str(path), "--resume", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is being written by another run" in err, err
    assert _state(path) == before
    holder.stdin.close()
