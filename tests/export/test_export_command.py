"""``pvp-workbench export``: bad input is one line and exit 2 with nothing written, a failure or
Ctrl-C part-way leaves nothing behind, ``--force`` replaces only with a whole export."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pvp.dataset import DatasetMeta, DatasetWriter
from pvp.export import files
from tests.cli.test_bad_input import refused
from tests.processes import can_mount_tmpfs
from workbench.cli import main

from .conftest import LENGTHS, write_dataset

ROOT = Path(__file__).resolve().parents[2]


def _tree(root: Path) -> set[str]:
    """Every file and folder under ``root``, hidden ones included."""
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    write_dataset(tmp_path / "pvp.hdf5")
    (tmp_path / "junk.hdf5").write_bytes(b"not a dataset")
    (tmp_path / "done").mkdir()
    (tmp_path / "done" / "meta.json").write_text("an earlier export\n")
    with DatasetWriter(
        tmp_path / "empty.hdf5", DatasetMeta("pvp", "none", "dishrack", False, 0, {})
    ):
        pass
    return tmp_path


@pytest.mark.parametrize(
    "argv, message",
    [
        (["{dir}/missing.hdf5", "{dir}/out"], "missing.hdf5"),
        (["{dir}/junk.hdf5", "{dir}/out"], "not a pvp-workbench dataset"),
        (["{dir}/empty.hdf5", "{dir}/out"], "holds no episodes"),
        (["{dir}/pvp.hdf5", "{dir}/done"], "already exists; choose another OUT or pass --force"),
        (["{dir}/pvp.hdf5", "{dir}/junk.hdf5/out"], "is a file, not a folder"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(capsys, folder, argv, message):
    before = _tree(folder)
    err = refused(capsys, folder, ["export", "--format", "lerobot", *argv])
    assert message in err
    assert _tree(folder) == before  # no folder left either


def test_an_unknown_format_is_refused(capsys, folder):
    err = refused(capsys, folder, ["export", "--format", "rlds", "{dir}/pvp.hdf5", "{dir}/out"])
    assert "invalid choice: 'rlds'" in err


@pytest.fixture
def fails_on_third_episode(monkeypatch):
    def install(error: BaseException) -> None:
        add = files.EpisodeFiles.add
        calls = []

        def failing(self, table, frames):
            calls.append(1)
            if len(calls) == 3:
                raise error
            return add(self, table, frames)

        monkeypatch.setattr(files.EpisodeFiles, "add", failing)

    return install


def test_a_write_failure_part_way_leaves_nothing(capsys, folder, fails_on_third_episode):
    fails_on_third_episode(OSError(28, "No space left on device"))
    before = _tree(folder)
    argv = ["export", "--format", "lerobot", str(folder / "pvp.hdf5"), str(folder / "new/out")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "No space left on device" in err and "nothing was written" in err
    assert len(err.splitlines()) == 1
    assert _tree(folder) == before  # not even the parent folder it made


def test_ctrl_c_part_way_leaves_nothing_and_says_so(capsys, folder, fails_on_third_episode):
    fails_on_third_episode(KeyboardInterrupt())
    before = _tree(folder)
    assert (
        main(["export", "--format", "lerobot", str(folder / "pvp.hdf5"), str(folder / "o")]) == 130
    )
    assert "interrupted; nothing was written" in capsys.readouterr().err
    assert _tree(folder) == before


def test_force_replaces_an_old_folder_only_with_a_whole_export(
    capsys, folder, fails_on_third_episode
):
    argv = ["export", "--format", "lerobot", str(folder / "pvp.hdf5"), str(folder / "done")]
    assert main([*argv, "--force"]) == 0
    out = capsys.readouterr().out
    assert f"{len(LENGTHS)} episodes (3 placed), {sum(LENGTHS)} frames" in out
    info = json.loads((folder / "done/meta/info.json").read_text())
    assert info["total_frames"] == sum(LENGTHS)
    assert not (folder / "done" / "meta.json").exists()
    before = {p: (folder / p).read_bytes() for p in _tree(folder) if (folder / p).is_file()}
    fails_on_third_episode(OSError(5, "Input/output error"))
    assert main([*argv, "--force"]) == 2
    after = {p: (folder / p).read_bytes() for p in _tree(folder) if (folder / p).is_file()}
    assert after == before  # the earlier export stays as it was


@pytest.mark.skipif(not can_mount_tmpfs(), reason="needs a user mount namespace for a tmpfs")
@pytest.mark.parametrize("size", ["16k", "96k"])  # full in the frame rows, or in the video
def test_a_disk_that_fills_up_ends_in_one_line_and_leaves_it_empty(tmp_path, size):
    data = write_dataset(tmp_path / "pvp.hdf5")
    disk = tmp_path / "disk"
    disk.mkdir()
    export = f"{sys.executable} -m workbench.cli export --format lerobot {data} {disk}/out"
    script = f"mount -t tmpfs -o size={size} tmpfs {disk} && ({export}; echo rc=$?) && ls -A {disk}"
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="egl")
    done = subprocess.run(
        ["unshare", "-rm", "sh", "-c", script], env=env, capture_output=True, text=True
    )
    lines = done.stdout.split("\n")
    rc = next(line for line in lines if line.startswith("rc="))
    assert rc == "rc=2", done.stdout + done.stderr
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        f"pvp-workbench export: error: cannot write {disk}/out"
    )
    assert "nothing was written" in err[0]
    assert lines[lines.index(rc) + 1 :] == [""], done.stdout  # nothing left on the disk
