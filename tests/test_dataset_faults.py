"""Faults of the disk and of the file: a full disk, a damaged demo.

A full disk must end a run with one line naming the file and the free space, every finished
episode whole and the file resumable. One damaged demo must not make the whole file
unreadable: readers list it and read the rest, and a resume continues after the last good one.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

import pvp.dataset as dataset
from pvp.dataset import DatasetWriter, EpisodeData, disk, open_dataset
from pvp.errors import DatasetError, OutputError
from tests.policy.conftest import write_demos
from tests.processes import can_mount_tmpfs
from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _again(reader, i: int) -> EpisodeData:
    """Episode ``i`` of a file, to be written once more."""
    ep = reader.episode(i)
    return EpisodeData(ep.actions, ep.states, dict(ep.obs), dict(ep.attrs))


def test_no_room_for_an_episode_is_refused_before_the_file_is_touched(tmp_path, monkeypatch):
    path = write_demos(tmp_path / "d.hdf5", [5, 6])
    reader = open_dataset(path)
    before = path.read_bytes()
    writer = DatasetWriter(path, reader.meta, resume=True)
    monkeypatch.setattr(disk, "free_bytes", lambda _path: 100_000)  # an injected full disk
    with pytest.raises(OutputError) as info:
        writer.add_episode(_again(reader, 0))
    message = str(info.value)
    assert f"no space for demo_2 in {path}: 0.1 MB free on its disk" in message
    assert "keeps its 2 episodes" in message and "--resume" in message
    assert "\n" not in message
    with pytest.raises(OutputError, match="no space for the intervention count"):
        writer.add_intervention()
    assert path.read_bytes() == before
    monkeypatch.undo()
    assert writer.add_episode(_again(reader, 0)) == 2


@pytest.mark.skipif(not can_mount_tmpfs(), reason="needs a user mount namespace for a tmpfs")
def test_collect_on_a_disk_that_fills_ends_in_one_line_and_keeps_its_episodes(tmp_path):
    # A 2.4 MB tmpfs, private to the command's mount namespace: room for a few episodes
    # (about 0.45 MB each) before the next one does not fit.
    disk = tmp_path / "disk"
    disk.mkdir()
    out = disk / "pvp.hdf5"
    copy = tmp_path / "copy.hdf5"
    cli = f"{sys.executable} -m workbench.cli collect --episodes 20 --out {out}"
    script = (
        f"mount -t tmpfs -o size=2400k tmpfs {disk} && "
        f"{{ {cli} > /dev/null 2> {tmp_path}/err; echo $? > {tmp_path}/rc; }}; cp {out} {copy}"
    )
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(ROOT))
    subprocess.run(["unshare", "-rm", "sh", "-c", script], env=env, check=True, timeout=600)
    err = (tmp_path / "err").read_text().strip()
    assert (tmp_path / "rc").read_text().strip() == "2", err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "no space for demo_" in err and str(out) in err and "MB free on its disk" in err
    reader = open_dataset(copy, verify=True)
    assert reader.num_episodes >= 1 and not reader.damaged
    assert f"keeps its {reader.num_episodes} episodes" in err
    writer = DatasetWriter(copy, reader.meta, resume=True)
    assert writer.add_episode(_again(reader, 0)) == reader.num_episodes


def _damage(path: Path, name: str, how: str) -> None:
    """Damage one demo of a file as a bad disk or an interrupted edit would."""
    with h5py.File(path, "r+" if how == "missing array" else "r") as f:
        group = f[f"data/{name}"]
        if how == "missing array":
            del group["actions"]
            return
        if how == "object header":
            offset = h5py.h5o.get_info(group.id).addr
        else:  # one compressed frame of the wrist camera
            offset = group["obs/wrist_rgb"].id.get_chunk_info(1).byte_offset + 16
    with open(path, "r+b") as raw:
        raw.seek(offset)
        raw.write(b"\x00" * 64)


HOW = ("missing array", "object header", "compressed frame")


@pytest.mark.parametrize("how", HOW)
def test_info_names_the_damaged_demo_and_reads_the_rest(tmp_path, capsys, how) -> None:
    path = write_demos(tmp_path / "d.hdf5", [5, 6, 7, 5, 6])
    _damage(path, "demo_1", how)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "episodes 4 (4 placed, 0 unplaced), samples 23" in out
    assert "damaged, not read: demo_1 (" in out
    reader = open_dataset(path, verify=True)
    assert reader.indices == (0, 2, 3, 4) and list(reader.damaged) == ["demo_1"]
    assert reader.placed_indices() == (0, 2, 3, 4)
    assert [reader.episode(i).num_samples for i in reader.indices] == [5, 7, 5, 6]
    with pytest.raises(DatasetError, match="demo_1 is damaged"):
        reader.episode(1)


@pytest.mark.parametrize("how", HOW)
def test_resume_continues_after_the_last_good_demo(tmp_path, how) -> None:
    path = write_demos(tmp_path / "d.hdf5", [5, 6, 7])
    _damage(path, "demo_1", how)
    reader = open_dataset(path, verify=True)
    writer = DatasetWriter(path, reader.meta, resume=True)
    assert writer.episodes == 2 and writer.next_index == 3
    assert writer.add_episode(_again(reader, 0)) == 3
    writer.write_masks([3])
    after = open_dataset(path, verify=True)
    assert after.indices == (0, 2, 3) and list(after.damaged) == ["demo_1"]
    assert after.masks["3_demos"] == ("demo_0", "demo_2", "demo_3")


def test_a_damaged_last_demo_is_written_again(tmp_path) -> None:
    path = write_demos(tmp_path / "d.hdf5", [5, 6, 7])
    _damage(path, "demo_2", "compressed frame")
    reader = open_dataset(path, verify=True)
    writer = DatasetWriter(path, reader.meta, resume=True)
    assert writer.episodes == 2 and writer.next_index == 2
    assert writer.add_episode(_again(reader, 1)) == 2
    after = open_dataset(path, verify=True)
    assert after.indices == (0, 1, 2) and not after.damaged


def test_a_new_dataset_is_readable_by_others(tmp_path) -> None:
    """mkstemp makes the file owner-only; a dataset gets the mode open() would give it."""
    path = write_demos(tmp_path / "d.hdf5", [5])
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def test_a_refused_resume_leaves_the_file_as_it_was(tmp_path) -> None:
    path = write_demos(tmp_path / "d.hdf5", [5, 6])
    os.utime(path, (1_000_000_000, 1_000_000_000))  # an mtime any write would move
    before = (path.read_bytes(), path.stat().st_mtime_ns)
    other = dataset.DatasetMeta("pvp", "none", "dishrack", True, 0, {"test": True})
    with pytest.raises(DatasetError, match="other settings|noise_augmented"):
        DatasetWriter(path, other, resume=True)
    assert (path.read_bytes(), path.stat().st_mtime_ns) == before


@pytest.mark.skipif(not os.access("/proc", os.W_OK), reason="only root's access() says yes there")
def test_a_folder_that_access_calls_writable_but_is_not_is_refused_by_name() -> None:
    # Root passes os.access in /proc (as where NFS maps root to nobody); only a write tells.
    meta = dataset.DatasetMeta("pvp", "none", "dishrack", False, 0, {})
    with pytest.raises(OutputError, match="directory /proc is not writable"):
        DatasetWriter(Path("/proc/pvp-never.hdf5"), meta)
    assert not Path("/proc/pvp-never.hdf5").exists()


def test_the_write_probe_leaves_nothing_behind(tmp_path) -> None:
    meta = dataset.DatasetMeta("pvp", "none", "dishrack", False, 0, {})
    DatasetWriter(tmp_path / "d.hdf5", meta).close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.hdf5"]
