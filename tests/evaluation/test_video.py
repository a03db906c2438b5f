"""Rollout videos: a file under a video's name is a finished rollout's, read back whole; an
interrupted rollout leaves none; a full disk ends in one line; an earlier evaluation's videos
are not replaced without --force."""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import pvp.evaluation.video as video
from pvp.errors import OutputError
from pvp.evaluation.video import RolloutVideo, video_name
from pvp.policy.checkpoint import RunSpec
from pvp.policy.config import preset
from pvp.policy.sources import DataPart
from pvp.policy.train import train_policy
from tests.policy.conftest import write_demos
from tests.processes import can_mount_tmpfs, spawn
from workbench.cli import main
from workbench.cli.evaluate import check_video_dir

ROOT = Path(__file__).resolve().parents[2]


class _Overview:
    """The overview camera's stand-in: noise frames, no scene needed."""

    def __init__(self, scene, width: int, height: int) -> None:
        self.shape, self.rng = (height, width, 3), np.random.default_rng(0)

    def rgb(self) -> np.ndarray:
        return self.rng.integers(0, 255, self.shape, dtype=np.uint8)

    def close(self) -> None:
        pass


@pytest.fixture(autouse=True)
def _no_scene(monkeypatch):
    monkeypatch.setattr(video, "OverviewCamera", _Overview)


WRIST = np.zeros((128, 128, 3), np.uint8)


def _frames(path: Path) -> int:
    return video._frames_in(path)


def test_a_finished_rollout_gets_its_name_and_reads_back_whole(tmp_path):
    path = tmp_path / video_name(3)
    with RolloutVideo(path, None) as v:
        for _ in range(4):
            v.add(WRIST)
        assert not path.exists()  # under its temporary name while the rollout runs
    assert _frames(path) == 4
    assert os.listdir(tmp_path) == ["rollout_3.mp4"]


def test_an_interrupted_rollout_leaves_no_video_and_keeps_the_earlier_one(tmp_path):
    path = tmp_path / video_name(0)
    path.write_bytes(b"an earlier, finished video")
    with pytest.raises(KeyboardInterrupt), RolloutVideo(path, None) as v:
        v.add(WRIST)
        raise KeyboardInterrupt
    assert path.read_bytes() == b"an earlier, finished video"
    assert os.listdir(tmp_path) == ["rollout_0.mp4"]


def test_no_room_for_a_frame_ends_in_one_line_and_leaves_no_video(tmp_path, monkeypatch):
    path = tmp_path / video_name(0)
    with RolloutVideo(path, None) as v:
        v.add(WRIST)
        usage = shutil.disk_usage(tmp_path)
        monkeypatch.setattr(video.shutil, "disk_usage", lambda _p: usage._replace(free=50_000))
        with pytest.raises(OutputError) as info:
            v.add(WRIST)
        monkeypatch.undo()
    message = str(info.value)
    assert message.startswith(f"no space for the video {path}: 0.1 MB free on its disk")
    assert "\n" not in message


FILLS = """
import sys
import numpy as np
import pvp.evaluation.video as video
from pvp.errors import OutputError
from tests.evaluation.test_video import _Overview

video.OverviewCamera = _Overview
video._FRAME_BYTES = 0  # let every frame go to the writer, as if the room had been checked
try:
    with video.RolloutVideo(sys.argv[1], None) as v:
        for _ in range(40):
            v.add(np.zeros((128, 128, 3), np.uint8))
except OutputError as exc:
    print(exc)
"""


@pytest.mark.skipif(not can_mount_tmpfs(), reason="needs a user mount namespace for a tmpfs")
def test_frames_lost_to_a_full_disk_are_caught_when_the_file_is_read_back(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    path = disk / video_name(0)
    cmd = f"{sys.executable} -c '{FILLS}' {path}"
    script = f"mount -t tmpfs -o size=256k tmpfs {disk} && {cmd} && ls -a {disk}"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run(
        ["unshare", "-rm", "sh", "-c", script], env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.split()
    assert f"cannot write the video {path}:" in out.stdout, out.stdout
    assert "rollout_0.mp4" not in lines and ".rollout_0.tmp.mp4" not in lines


def test_videos_of_an_earlier_evaluation_are_kept_without_force(tmp_path, capsys):
    data = write_demos(tmp_path / "d.hdf5", [6, 5, 7])
    p = preset("ci", "gaussian")
    spec = RunSpec(
        (DataPart(str(data), 3),), "ci", p.network, dataclasses.replace(p.train, steps=2)
    )
    run = train_policy(spec, tmp_path / "run", device="cpu").folder
    videos = tmp_path / "videos"
    videos.mkdir()
    (videos / "rollout_1.mp4").write_bytes(b"earlier")
    args = ["eval", "--ckpt", str(run), "--rollouts", "2", "--video", str(videos)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert f"--video {videos} already holds rollout_1.mp4 of an earlier evaluation" in err
    assert "--force" in err
    assert (videos / "rollout_1.mp4").read_bytes() == b"earlier"
    assert not (run / "eval.json").exists()
    check_video_dir(videos, 1, force=False)  # rollout_0 only: nothing to replace
    check_video_dir(videos, 2, force=True)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    """A policy trained two steps: enough to roll out (badly)."""
    folder = tmp_path_factory.mktemp("tiny")
    data = write_demos(folder / "d.hdf5", [6, 5, 7])
    p = preset("ci", "gaussian")
    spec = RunSpec(
        (DataPart(str(data), 3),), "ci", p.network, dataclasses.replace(p.train, steps=2)
    )
    return train_policy(spec, folder / "run", device="cpu").folder


def test_a_killed_evaluations_temporary_video_is_removed_by_the_next(tiny_run, tmp_path):
    videos = tmp_path / "videos"
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(ROOT))
    argv = ["eval", "--ckpt", str(tiny_run), "--rollouts", "2", "--video", str(videos)]
    child = spawn(
        [sys.executable, "-m", "workbench.cli", *argv, "--out", str(tmp_path / "first.json")],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    litter = videos / ".rollout_1.tmp.mp4"  # the second rollout's: the rerun writes only 0
    deadline = time.monotonic() + 300
    while not litter.exists() and child.poll() is None:
        assert time.monotonic() < deadline, "the second rollout did not start"
        time.sleep(0.1)
    os.killpg(child.pid, signal.SIGKILL)  # nothing of it can tidy up
    child.wait()
    assert litter.exists(), "the killed rollout left nothing to clean"
    rerun = [*argv[:4], "1", "--horizon", "2", "--video", str(videos), "--force"]
    assert main(rerun) == 0
    assert sorted(p.name for p in videos.iterdir()) == ["rollout_0.mp4"]


def test_a_second_evaluation_into_a_held_video_folder_is_refused(tiny_run, tmp_path, capsys):
    videos = tmp_path / "videos"
    with video.VideoFolder(videos):
        argv = ["eval", "--ckpt", str(tiny_run), "--rollouts", "1", "--video", str(videos)]
        assert main([*argv, "--out", str(tmp_path / "e.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is being written by another run" in err, err
    assert "choose another --video" in err
    assert not (tmp_path / "e.json").exists()
