"""``pvp-workbench export``: a dataset in another tool's format (LeRobotDataset v3.0)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

FORMATS = ("lerobot",)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export`` sub-command."""
    p = sub.add_parser(
        "export",
        help="write a dataset as a LeRobotDataset v3.0 folder",
        description=(
            "Write FILE (a pvp-workbench HDF5 dataset) as a LeRobotDataset v3.0 folder OUT: "
            "parquet frames, an MP4 of the wrist camera, and LeRobot's metadata. Every "
            "episode is exported; meta/episodes says which placed their object."
        ),
    )
    p.add_argument("--format", choices=FORMATS, required=True, help="the format to write")
    p.add_argument("file", type=Path, metavar="FILE", help="the .hdf5 dataset")
    p.add_argument("out", type=Path, metavar="OUT", help="the folder to create")
    p.add_argument("--force", action="store_true", help="replace OUT if it exists")
    p.set_defaults(func=run, kept=kept)


def kept(args: argparse.Namespace) -> str:
    """What an interrupted export leaves (the CLI's Ctrl-C line)."""
    if args.out.exists():
        return f"{args.out} was not changed"
    return f"nothing was written ({args.out} was not created)"


def run(args: argparse.Namespace) -> int:
    """Export with a progress bar; print what was written."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from pvp.export.lerobot import export_lerobot

    t0 = time.perf_counter()
    with Progress(
        TextColumn("[bold]export"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        transient=False,
    ) as progress:
        bar = progress.add_task("export", total=None, info="reading")

        def on_episode(done: int, total: int) -> None:
            rate = done / max(time.perf_counter() - t0, 1e-9)
            progress.update(bar, completed=done, total=total, info=f"{rate:.1f} episodes/s")

        result = export_lerobot(args.file, args.out, force=args.force, on_episode=on_episode)
    print(
        f"{result.out}: LeRobotDataset v3.0, {result.episodes} episodes ({result.placed} placed), "
        f"{result.frames} frames, task {result.tasks[0]!r}, {result.bytes / 1e6:.1f} MB "
        f"({time.perf_counter() - t0:.1f} s)"
    )
    return 0
