"""``pvp-workbench compare``: PvP against kinesthetic demos across dataset sizes and seeds."""

from __future__ import annotations

import argparse
from pathlib import Path

from pvp.policy.config import (
    COMPONENT_CHOICES,
    DEFAULT_HEAD,
    HEADS,
    MODE_CHOICES,
    PRESETS,
    ChunkExecution,
)
from workbench.cli.workers import add_worker_arguments, executor_name


def add_sweep_arguments(p: argparse.ArgumentParser, default_out: str) -> None:
    """Options every study shares: preset, executor, output folder, rollout settings."""
    p.add_argument(
        "--preset",
        choices=PRESETS,
        default="cpu",
        help="policy network and training: cpu (small CNN), paper (ResNet18), ci (tiny)",
    )
    add_worker_arguments(p, "one per CPU core the preset's threads allow")
    p.add_argument("--horizon", type=int, default=100, help="most policy steps per rollout")
    p.add_argument(
        "--mode", choices=MODE_CHOICES, default="sample", help="mixture mode at low noise"
    )
    p.add_argument(
        "--component",
        choices=COMPONENT_CHOICES,
        default=ChunkExecution().component,
        help="which of a chunked mixture's components each prediction acts on (as eval's "
        "--component; default %(default)s)",
    )
    p.add_argument(
        "--chunk",
        type=int,
        default=0,
        help="actions each policy predicts from one observation (default: the preset's)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the collected data and starts")
    p.add_argument("--out", type=Path, default=Path(default_out), help="output folder")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``compare`` sub-command."""
    p = sub.add_parser(
        "compare",
        help="train and evaluate PvP and kinesthetic policies across dataset sizes and seeds",
        description=(
            "Collect what is missing (noise-augmented PvP demos; kinesthetic demos from the "
            "simulated teacher unless --kinesthetic names a file), train one policy per size, "
            "seed and source on nested subsets, evaluate every policy on the same held-out "
            "starts, and write results.json, report.md, success_vs_size.png and lengths.png "
            "into --out. Finished runs are kept and skipped when the command is repeated, "
            "also with another --seeds in the same --out."
        ),
    )
    p.add_argument("--sizes", default=None, help="training demos, e.g. 8,16,32 (preset default)")
    p.add_argument("--seeds", type=int, default=None, help="training seeds per size and source")
    p.add_argument("--rollouts", type=int, default=None, help="evaluation starts per policy")
    p.add_argument(
        "--policy",
        choices=HEADS,
        default=DEFAULT_HEAD,
        help=f"action head (default {DEFAULT_HEAD})",
    )
    p.add_argument("--pvp", type=Path, default=None, help="PvP dataset to use (else collected)")
    p.add_argument(
        "--kinesthetic", type=Path, default=None, help="kinesthetic dataset (else simulated)"
    )
    add_sweep_arguments(p, "report")
    p.set_defaults(func=run)


def _settings(args: argparse.Namespace):
    from analysis.settings import compare_settings, parse_sizes

    return compare_settings(
        sizes=None if args.sizes is None else parse_sizes(args.sizes),
        seeds=args.seeds,
        rollouts=args.rollouts,
        head=args.policy,
        preset=args.preset,
        pvp=None if args.pvp is None else str(args.pvp),
        kinesthetic=None if args.kinesthetic is None else str(args.kinesthetic),
        horizon=args.horizon,
        mode=args.mode,
        seed=args.seed,
        chunk=args.chunk,
        component=args.component,
    )


def run_study_command(args: argparse.Namespace, settings) -> int:
    """Check everything, then run the study with one progress bar; print where the report is."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from analysis.sweep import REPORT_FILE, check_study, finished_runs, run_study
    from pvp.executor import default_workers, make_executor
    from workbench.output import check_writable_dir

    check_writable_dir(args.out)
    check_study(settings, args.out)
    threads = settings.training.threads
    workers = default_workers(threads) if args.workers is None else args.workers
    use_ray = args.ray is not None
    executor = make_executor(workers, args.ray or None, use_ray, threads)
    name = executor_name(args)
    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    try:
        with Progress(*columns) as progress:
            bar = progress.add_task(settings.study, total=1)

            def on_progress(what: str, done: int, total: int) -> None:
                progress.update(bar, description=what, completed=done, total=total)

            outcome = run_study(settings, args.out, executor, on_progress, name)
    except KeyboardInterrupt:
        executor.abort()
        print(
            f"interrupted; {finished_runs(args.out)} finished runs and the collected data are "
            f"kept in {args.out} (repeat the command to continue)"
        )
        return 130
    finally:
        executor.close()
    seconds = outcome.timing.seconds.total
    print(f"report: {args.out / REPORT_FILE} ({', '.join(outcome.files)}; {seconds:.0f} s)")
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the comparison."""
    return run_study_command(args, _settings(args))
