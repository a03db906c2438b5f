"""``pvp-workbench ablate``: ``robustness`` (naive vs CCG vs CCG+TR interventions),
``noise`` (Gaussian and mixture policies on data with and without noise augmentation) and
``corrections`` (N PvP demos plus k simulated corrections against N + k PvP demos)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from analysis.settings import NOISE_ROLLOUTS
from pvp.tasks import task_named
from pvp.words import counted
from workbench.cli.collect import add_collection_arguments, collection_config
from workbench.cli.compare import add_sweep_arguments, run_study_command
from workbench.cli.workers import collection_executor, running
from workbench.output import check_writable_dir, write_files
from workbench.scene_options import describe_rack


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``ablate`` sub-command and its studies."""
    p = sub.add_parser(
        "ablate", help="ablation studies: PvP's robustness, noise augmentation, corrections"
    )
    studies = p.add_subparsers(dest="study", metavar="STUDY", required=True)
    r = studies.add_parser(
        "robustness",
        help="interventions of naive, CCG and CCG+TR over the same number of episodes",
        description=(
            "Collect --episodes episodes with each ablation of --variants (in memory), then write "
            "robustness.md (table) and robustness.png (bar chart) into --out."
        ),
    )
    r.add_argument("--episodes", type=int, default=128, help="episodes per ablation")
    r.add_argument("--out", type=Path, default=Path("ablation"), help="output folder")
    r.add_argument("--force", action="store_true", help="replace the files of an earlier run")
    r.add_argument(
        "--variants",
        default="naive,ccg,ccg+tr",
        metavar="LIST",
        help="the ablations to run, comma-separated (default naive,ccg,ccg+tr); a variant's "
        "row is the same whichever others run beside it",
    )
    add_collection_arguments(r)
    r.set_defaults(func=run, kept=lambda args: f"nothing was written to {args.out}")
    n = studies.add_parser(
        "noise",
        help="Gaussian and 5-mode mixture policies, trained on data with and without noise",
        description=(
            "Collect --demos PvP demos with and without noise augmentation, train a Gaussian "
            "(deterministic at low noise) and a 5-mode mixture policy on each with every seed, "
            "evaluate all of them on the same starts, and write results.json, report.md "
            "(the paper's Table I), noise.png and lengths.png into --out."
        ),
    )
    n.add_argument("--demos", type=int, default=128, help="training demos per policy")
    _add_seeds_and_rollouts(n)
    add_sweep_arguments(n, "ablation_noise")
    n.set_defaults(func=run_noise)
    _register_corrections(studies)


def _add_seeds_and_rollouts(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=int, default=3, help="training seeds per policy")
    p.add_argument(
        "--rollouts",
        type=int,
        default=NOISE_ROLLOUTS,
        help=f"evaluation starts per policy (default {NOISE_ROLLOUTS})",
    )


def _register_corrections(studies: argparse._SubParsersAction) -> None:
    from pvp.policy.config import DEFAULT_HEAD, HEADS, SEGMENTS

    c = studies.add_parser(
        "corrections",
        help="N PvP demos plus k simulated corrections against N + k PvP demos",
        description=(
            "Collect --demos + --corrections noise-augmented PvP demos; per training seed, "
            "train on the first --demos and on all of them, let the simulated corrector take "
            "over --corrections rollouts of the smaller policy (starts of the seed tree's "
            "correction branch, never the evaluation's), train on the --demos demos plus "
            "those corrections, evaluate every policy on the same starts, and write "
            "results.json, report.md (with the paired test of corrections against more "
            "demos, and where the corrector took over), corrections.png and lengths.png "
            "into --out. Finished runs and correction files are kept when repeated."
        ),
    )
    c.add_argument("--demos", type=int, default=32, help="PvP demos of the base policy N")
    c.add_argument("--corrections", type=int, default=16, help="correction rollouts k (default 16)")
    _add_seeds_and_rollouts(c)
    c.add_argument(
        "--policy",
        choices=HEADS,
        default=DEFAULT_HEAD,
        help=f"action head (default {DEFAULT_HEAD})",
    )
    c.add_argument(
        "--segment",
        choices=SEGMENTS,
        default="expert",
        help="which steps of a correction train: the corrector's (default) or all",
    )
    add_sweep_arguments(c, "ablation_corrections")
    c.set_defaults(func=run_corrections)


def run_corrections(args: argparse.Namespace) -> int:
    """Run the corrections study."""
    from analysis.settings import corrections_settings

    settings = corrections_settings(
        demos=args.demos,
        corrections=args.corrections,
        head=args.policy,
        segment=args.segment,
        **_study_options(args),
    )
    return run_study_command(args, settings)


def run_noise(args: argparse.Namespace) -> int:
    """Run the noise-augmentation ablation."""
    from analysis.settings import noise_settings
    from pvp.errors import ConfigError

    if isinstance(args.demos, bool) or args.demos < 1:
        raise ConfigError(f"--demos must be a positive integer, got {args.demos}")
    settings = noise_settings(demos=args.demos, **_study_options(args))
    return run_study_command(args, settings)


def _study_options(args: argparse.Namespace) -> dict:
    """The settings every policy study takes from its command line."""
    names = ("seeds", "rollouts", "preset", "horizon", "mode", "seed", "chunk", "component")
    return {name: getattr(args, name) for name in names}


def run(args: argparse.Namespace) -> int:
    """Run the three variants (on workers), write table and chart."""
    from pvp.collection.chunks import CHUNK_EPISODES
    from pvp.collection.config import ABLATIONS
    from pvp.collection.run import check_episodes

    check_episodes(args.episodes)
    variants = _variants(args.variants, ABLATIONS)
    check_writable_dir(args.out, ("robustness.md", "robustness.png"), args.force)
    cfg = collection_config(args)
    chunks = len(variants) * -(-args.episodes // CHUNK_EPISODES)
    with running(collection_executor(args, chunks)) as executor:
        rows, failures = _run_variants(args, cfg, executor, variants)
    _report(args, cfg, rows, failures)
    return 0


def _variants(text: str, known: tuple[str, ...]) -> tuple[str, ...]:
    """The ``--variants`` list, in the order given, each known and named once."""
    from pvp.errors import ConfigError

    names = tuple(v.strip() for v in text.split(","))
    unknown = [v for v in names if v not in known]
    if unknown or not names or len(set(names)) != len(names):
        raise ConfigError(
            f"--variants must name some of {', '.join(known)} once each, comma-separated, "
            f"got {text!r}"
        )
    return names


def _run_variants(args: argparse.Namespace, cfg, executor, variants: tuple[str, ...]):
    """Run the variants with a progress bar each; their rows and interventions."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from pvp.collection.ablation import run_robustness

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

        rows = run_robustness(cfg, args.episodes, on_cycle, executor, variants)
    return rows, failures


def _report(args: argparse.Namespace, cfg, rows, failures) -> None:
    """Write robustness.md and robustness.png; print the table."""
    from analysis.plots import interventions_bars
    from pvp.collection.ablation import format_failures, format_table

    table = format_table(rows)
    shuffle = f"every {counted(cfg.shuffle_every, 'episode')}" if cfg.shuffle_every else "never"
    has_rack = task_named(args.task).has_rack
    rack = f"Rack: {describe_rack(cfg.scene.rack)}.\n" if has_rack else ""
    header = (
        f"# Robustness ablation: task {args.task}, seed {args.seed}, depth model "
        f"{args.depth_model}, {counted(args.episodes, 'episode')} per variant\n\n"
        f"{rack}Schedule {cfg.schedule}; plates re-stood {shuffle}.\n\n"
    )
    details = "\n\n## Interventions\n\n" + format_failures(failures)
    png = interventions_bars(
        [r.ablation for r in rows],
        [r.failures for r in rows],
        f"Interventions in {counted(args.episodes, 'episode')} per variant",
    )
    write_files(
        args.out,
        {
            "robustness.md": (header + table + details + "\n").encode(),
            "robustness.png": png,
        },
    )
    print(table)
    for r in rows:
        if r.stopped:
            print(
                f"pvp-workbench ablate: the {r.ablation} variant {r.stopped}; its row counts "
                f"its {counted(r.episodes, 'episode')}",
                file=sys.stderr,
            )
    print(f"wrote robustness.md and robustness.png to {args.out}")
