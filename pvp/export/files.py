"""The data and video files of a LeRobot v3.0 export, filled one episode at a time.

LeRobot v3.0 keeps many episodes in one file: ``data/chunk-CCC/file-FFF.parquet`` holds their
frames, and ``videos/<camera>/chunk-CCC/file-FFF.mp4`` their camera frames back to back, each
episode found by its time span in the file. Here an episode never straddles two files: a
new pair of files starts when the next episode would pass ``max_file_frames``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pvp.errors import OutputError

CHUNKS_SIZE = 1000  # files per chunk folder, LeRobot's default
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
# MPEG-4 Part 2: OpenCV's built-in encoder; FFmpeg, PyAV and torchcodec decode it.
VIDEO_CODEC = "mpeg4"
_FOURCC = "mp4v"


@dataclass(frozen=True)
class Placement:
    """Where an episode went.

    Attributes:
        chunk_index: Its files' chunk folder.
        file_index: Its files' number within the chunk.
        from_timestamp: Where it starts in the video (s).
        to_timestamp: Where it ends in the video (s).
    """

    chunk_index: int
    file_index: int
    from_timestamp: float
    to_timestamp: float


class Mp4:
    """RGB frames into an MP4 file at a fixed rate; :meth:`close` checks it reads back whole.

    Raises:
        OutputError: The file cannot be opened, or does not hold every frame written.
    """

    def __init__(self, path: Path, fps: int, size: tuple[int, int]) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        height, width = size
        fourcc = cv2.VideoWriter_fourcc(*_FOURCC)
        self._writer = cv2.VideoWriter(str(path), fourcc, float(fps), (width, height))
        if not self._writer.isOpened():
            raise OutputError(f"cannot write the video {path}")
        self.frames = 0

    def add(self, frames: np.ndarray) -> None:
        """Append (F, H, W, 3) uint8 RGB frames."""
        for frame in frames:
            self._writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        self.frames += len(frames)

    def release(self) -> None:
        """Finish the file without checking it."""
        self._writer.release()

    def close(self) -> None:
        """Finish the file and check its frame count."""
        self._writer.release()
        held = frames_in(self.path) if _has_index(self.path) else 0
        if held != self.frames:
            raise OutputError(
                f"the video {self.path.name} holds {max(held, 0)} of the {self.frames} "
                "frames written"
            )


def _has_index(path: Path) -> bool:
    """Whether an MP4 file has its ``moov`` box, the index written when the file is closed:
    a disk that filled up leaves the file without it (and FFmpeg complains aloud)."""
    try:
        with open(path, "rb") as f:
            while header := f.read(8):
                if len(header) < 8:
                    return False
                size, kind = int.from_bytes(header[:4], "big"), header[4:]
                if kind == b"moov":
                    return True
                if size == 1:  # a 64-bit size follows the type
                    size = int.from_bytes(f.read(8), "big") - 8
                if size < 8:  # 0: the box runs to the end of the file
                    return False
                f.seek(size - 8, 1)
    except OSError:
        return False
    return False


def frames_in(path: Path) -> int:
    """Frames a video file holds as a reader sees them (-1 if it cannot be opened)."""
    capture = cv2.VideoCapture(str(path))
    try:
        return int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) if capture.isOpened() else -1
    finally:
        capture.release()


class EpisodeFiles:
    """The export's data and video files: episodes appended in order, files rolled over.

    Args:
        root: The export folder.
        video_key: The camera feature's name (its folder under ``videos/``).
        fps: Frame rate of data and video.
        frame_size: (H, W) of the camera frames.
        max_file_frames: Frames per file before the next episode opens a new pair.
    """

    def __init__(
        self,
        root: Path,
        video_key: str,
        fps: int,
        frame_size: tuple[int, int],
        max_file_frames: int,
    ) -> None:
        self._root, self._video_key, self._fps = root, video_key, fps
        self._frame_size, self._max = frame_size, max_file_frames
        self._number = -1  # files opened so far, minus one
        self._frames = 0  # frames in the open pair
        self._table: pq.ParquetWriter | None = None
        self._video: Mp4 | None = None

    @property
    def files(self) -> int:
        """Data files (and as many videos) opened so far."""
        return self._number + 1

    def add(self, table: pa.Table, frames: np.ndarray) -> Placement:
        """Append one episode's frame rows and camera frames; says where they went."""
        if self._table is None or self._frames + table.num_rows > self._max:
            self._open_next(table.schema)
        start = self._frames
        self._table.write_table(table)
        self._video.add(frames)
        self._frames += table.num_rows
        chunk, file = divmod(self._number, CHUNKS_SIZE)
        return Placement(chunk, file, start / self._fps, self._frames / self._fps)

    def _open_next(self, schema: pa.Schema) -> None:
        self.close()
        self._number += 1
        chunk, file = divmod(self._number, CHUNKS_SIZE)
        data = self._root / DATA_PATH.format(chunk_index=chunk, file_index=file)
        data.parent.mkdir(parents=True, exist_ok=True)
        self._table = pq.ParquetWriter(data, schema, compression="snappy")
        video = VIDEO_PATH.format(video_key=self._video_key, chunk_index=chunk, file_index=file)
        self._video = Mp4(self._root / video, self._fps, self._frame_size)
        self._frames = 0

    def abandon(self) -> None:
        """Let go of the open files unchecked: an export that failed is removed whole."""
        table, video = self._table, self._video
        self._table = self._video = None
        if table is not None:
            table.close()
        if video is not None:
            video.release()

    def close(self) -> None:
        """Finish the open pair of files (again: nothing)."""
        table, video = self._table, self._video
        self._table = self._video = None
        if table is not None:
            table.close()
        if video is not None:
            video.close()
