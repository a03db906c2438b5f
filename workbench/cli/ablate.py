"""``pvp-workbench ablate robustness``: naive vs CCG vs CCG+TR interventions."""

from __future__ import annotations

import argparse
from pathlib import Path

from pvp.errors import OutputError
from workbench.cli.collect import add_collection_arguments
from workbench.output import check_writable_dir, write_files


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``ablate`` sub-command (one study so far: ``robustness``)."""
    p = sub.add_parser("ablate", help="ablation studies of the PvP collection loop")
    studies = p.add_subparsers(dest="study", metavar="STUDY", required=True)
    r = studies.add_parser(
        "robustness",
        help="interventions of naive, CCG and CCG+TR over the same number of episodes",
        description=(
            "Collect --episodes episodes with each ablation (in memory), then write "
            "robustness.md (table) and robustness.png (bar chart) into --out."
        ),
    )
    r.add_argument("--episodes", type=int, default=128, help="episodes per ablation")
    r.add_argument("--out", type=Path, default=Path("ablation"), help="output folder")
    add_collection_arguments(r)
    r.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the three variants with progress bars, write table and chart."""
    import cv2
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from pvp.collection.ablation import (
        bar_chart,
        format_failures,
        format_table,
        run_robustness,
    )
    from pvp.collection.config import CollectionConfig
    from pvp.collection.run import check_episodes

    check_episodes(args.episodes)
    check_writable_dir(args.out)
    cfg = CollectionConfig(task=args.task, query=args.query, noise=args.noise, seed=args.seed)
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
    ) as progress:
        bars: dict[str, int] = {}
        failures = []

        def on_cycle(name, result, stats) -> None:
            if result.outcome == "intervention":
                failures.append((name, result))
            if name not in bars:
                bars[name] = progress.add_task(name, total=args.episodes, info="")
            progress.update(
                bars[name],
                completed=stats.episodes,
                info=f"interventions {stats.interventions}  regrasps {stats.regrasps}",
            )

        rows = run_robustness(cfg, args.episodes, on_cycle)
    table = format_table(rows)
    header = (
        f"# Robustness ablation: task {args.task}, seed {args.seed}, "
        f"{args.episodes} episodes per variant\n\n"
    )
    details = "\n\n## Interventions\n\n" + format_failures(failures)
    ok, png = cv2.imencode(".png", bar_chart(rows)[..., ::-1])
    if not ok:
        raise OutputError("could not encode the bar chart as PNG; check the OpenCV install")
    write_files(
        args.out,
        {
            "robustness.md": (header + table + details + "\n").encode(),
            "robustness.png": png.tobytes(),
        },
    )
    print(table)
    print(f"wrote robustness.md and robustness.png to {args.out}")
    return 0
