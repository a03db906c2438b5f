"""How fast ``export --format lerobot`` runs and how large its folder is, against reading the
dataset alone.

The baseline reads every episode of FILE through the dataset reader (decompressing its
frames), which any export must do; the export then writes the same episodes as a LeRobot
v3.0 folder. It prints both times, their ratio, the time the video encoding and the
statistics took inside the export, and the folder's size, each also per frame.

    python benchmarks/export_speed.py FILE [--repeats 3]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from tempfile import TemporaryDirectory

from benchmarks.timing import Timer
from pvp.dataset import open_dataset
from pvp.export import files, lerobot


def read_all(path: Path) -> int:
    """Read every episode; returns the frames read."""
    reader = open_dataset(path)
    return sum(reader.episode(i).num_samples for i in reader.indices)


def timed_export(path: Path) -> tuple[float, lerobot.LeRobotExport, float, float]:
    """One export into a temporary folder: its seconds, result, and the seconds spent encoding
    video and computing statistics."""
    video, stats = Timer(files.Mp4.add), Timer(lerobot._StatsSum.episode)
    files.Mp4.add = lambda self, frames: video(self, frames)
    lerobot._StatsSum.episode = lambda self, table, rgb: stats(self, table, rgb)
    try:
        with TemporaryDirectory() as tmp:
            t = time.perf_counter()
            result = lerobot.export_lerobot(path, Path(tmp) / "out")
            seconds = time.perf_counter() - t
    finally:
        files.Mp4.add, lerobot._StatsSum.episode = video.fn, stats.fn
    return seconds, result, video.seconds, stats.seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file", type=Path, help="a pvp-workbench dataset")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each; the fastest counts")
    args = parser.parse_args()
    reads, exports = [], []
    for _ in range(args.repeats):
        t = time.perf_counter()
        frames = read_all(args.file)
        reads.append(time.perf_counter() - t)
        exports.append(timed_export(args.file))
    read = min(reads)
    export, result, video_s, stats_s = min(exports, key=lambda run: run[0])
    mb = result.bytes / 1e6
    print(f"{args.file}: {result.episodes} episodes, {frames} frames")
    print(f"read alone   {read:6.2f} s  {1e3 * read / frames:6.3f} ms/frame")
    print(f"export       {export:6.2f} s  {1e3 * export / frames:6.3f} ms/frame")
    print(f"  of which video encoding {video_s:.2f} s, statistics {stats_s:.2f} s")
    print(f"export / read  {export / read:.2f}")
    print(f"folder {mb:.2f} MB, {1e3 * mb / frames:.2f} kB/frame ({result.files} data file(s))")


if __name__ == "__main__":
    main()
