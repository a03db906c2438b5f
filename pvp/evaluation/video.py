"""Rollout videos: the wrist view the policy acts on beside the overview camera, as MP4.

A video is written under a temporary name beside its own (``.rollout_<i>.tmp.mp4``) and
renamed once its rollout has finished and the file has been read back whole, so a file under
the normal name is always a finished rollout's: an interrupted or failed rollout's partial
video is removed, and a disk that fills up ends the evaluation in one line. An evaluation
holds its folder (:class:`VideoFolder`): a second one writing there is refused, and the
temporary videos a killed one left (SIGKILL removes nothing) are removed.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import cv2
import numpy as np

from pvp.errors import OutputError
from pvp.locks import OutputLock
from pvp.sim.scene import Scene
from pvp.sim.sensors import OverviewCamera

VIDEO_HEIGHT = 240
OVERVIEW_WIDTH = 320
# OpenCV's writer reports no failure of a frame's write: a frame is written only with room
# for it uncompressed (an encoded one is far smaller), and the file is read back at the end.
_FRAME_BYTES = (VIDEO_HEIGHT + OVERVIEW_WIDTH) * VIDEO_HEIGHT * 3


def video_name(index: int) -> str:
    """The file name of start ``index``'s video."""
    return f"rollout_{index}.mp4"


def _temporary_of(path: Path) -> Path:
    """Where a video is written until its rollout has finished."""
    return path.with_name(f".{path.stem}.tmp{path.suffix}")


VIDEO_LOCK = ".videos.lock"
TEMPORARY_GLOB = ".rollout_*.tmp.mp4"


class VideoFolder:
    """One evaluation's hold on its video folder, from before its first rollout to its end.

    Made (with its parents) if missing, and locked, so that no other evaluation writes there
    meanwhile; every temporary video in it is then a killed evaluation's and is removed.

    Attributes:
        folder: The folder.
        removed: Names of the temporary videos removed.

    Raises:
        OutputError: Another evaluation holds the folder, or it cannot be written.
    """

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot write --video {self.folder}: {exc.strerror}") from None
        self._lock = OutputLock(self.folder / VIDEO_LOCK, f"--video {self.folder}", "--video")
        self.removed = tuple(sorted(p.name for p in self.folder.glob(TEMPORARY_GLOB)))
        for name in self.removed:
            (self.folder / name).unlink(missing_ok=True)

    def release(self) -> None:
        """Let go of the folder."""
        self._lock.release()

    def __enter__(self) -> VideoFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


class RolloutVideo:
    """Writes one frame per policy step: the wrist frame (scaled up) and the overview.

    Use as a context manager; :meth:`add` is the rollout's ``on_frame`` hook. The video
    appears under ``path`` when the block ends without an exception; with one, the partial
    file is removed.

    Raises:
        OutputError: The video cannot be written (no room for a frame, or the finished file
            does not read back whole).
    """

    def __init__(self, path: Path, scene: Scene, fps: float = 5.0) -> None:
        self.path = Path(path)
        self._tmp = _temporary_of(self.path)
        self._overview = OverviewCamera(scene, OVERVIEW_WIDTH, VIDEO_HEIGHT)
        size = (VIDEO_HEIGHT + OVERVIEW_WIDTH, VIDEO_HEIGHT)
        self._writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
        if not self._writer.isOpened():
            self._discard()
            raise OutputError(f"cannot write the video {self.path}")
        self.frames = 0

    def add(self, wrist: np.ndarray) -> None:
        """Append the current scene with the wrist frame the policy is about to act on."""
        free = shutil.disk_usage(self._tmp.parent).free
        if free < _FRAME_BYTES:
            raise OutputError(
                f"no space for the video {self.path}: {free / 1e6:.1f} MB free on its disk; "
                "free some space or leave out --video"
            )
        big = cv2.resize(wrist, (VIDEO_HEIGHT, VIDEO_HEIGHT), interpolation=cv2.INTER_NEAREST)
        both = np.concatenate([big, self._overview.rgb()], axis=1)
        self._writer.write(cv2.cvtColor(both, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        """Finish the file, check that it reads back whole, and give it its name.

        Raises:
            OutputError: The file does not hold every frame written.
        """
        self._writer.release()
        self._overview.close()
        try:
            if self.frames and _frames_in(self._tmp) != self.frames:
                raise OSError("the file does not read back whole")
            os.replace(self._tmp, self.path)
        except OSError as exc:
            self._tmp.unlink(missing_ok=True)
            free = shutil.disk_usage(self._tmp.parent).free / 1e6
            raise OutputError(
                f"cannot write the video {self.path}: {exc.strerror or exc} ({free:.1f} MB "
                "free on its disk); free some space or leave out --video"
            ) from None

    def _discard(self) -> None:
        self._writer.release()
        self._overview.close()
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> RolloutVideo:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:  # an interrupted or failed rollout: its partial video is not a result
            self._discard()


def _frames_in(path: Path) -> int:
    """Frames a video file holds as a reader sees them (-1 if it cannot be opened)."""
    capture = cv2.VideoCapture(str(path))
    try:
        if not capture.isOpened():
            return -1
        return int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        capture.release()
