"""``pvp-workbench eval``: roll a trained policy out from held-out starts and judge it."""

from __future__ import annotations

import argparse
import contextlib
import logging
import time
from pathlib import Path
from typing import TYPE_CHECKING

from pvp.evaluation.kinds import SCENE_CHOICES, START_KINDS, check_kind
from pvp.policy.config import CHUNKINGS, COMPONENT_CHOICES, MODE_CHOICES, ChunkExecution
from pvp.timing import HORIZON

if TYPE_CHECKING:  # the summary's module imports torch: the parser must start without it
    from pvp.evaluation.evaluate import EvalSummary

log = logging.getLogger(__name__)

DEFAULT_OUT = {"rack": "eval.json", "table": "eval_table.json"}  # in the run folder


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``eval`` sub-command."""
    p = sub.add_parser(
        "eval",
        help="evaluate a trained policy by rollouts in the simulation",
        description=(
            "Draw --rollouts held-out starts (a plate grasped by the grasp planner and carried "
            "to a sampled clearance pose; the starts' random streams never overlap a "
            "collection's), let the policy place it at 5 Hz at low noise, and judge every "
            "rollout with the placement test. Writes eval.json (eval_table.json for table "
            "starts: every rollout, its failure mode, the summary) and prints a table."
        ),
        epilog=(
            "--start rack picks each plate up from its own rack slot, as every PvP demo "
            "starts. --start table (dishrack policies) picks it up from a plate stand on the "
            "table beside the rack, where it stood instead of in its slot, and the policy "
            "must place it in any free slot: the paper's generalisation case. See "
            "docs/evaluation.md."
        ),
    )
    p.add_argument("--ckpt", type=Path, required=True, help="run folder made by train")
    p.add_argument("--rollouts", type=int, default=20, help="starts to evaluate (default 20)")
    p.add_argument(
        "--start",
        choices=START_KINDS,
        default="rack",
        help="where the plate is picked up: its rack slot (default) or a stand on the table",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the list of starts")
    p.add_argument(
        "--scene",
        choices=SCENE_CHOICES,
        default="data",
        help="where the starts are drawn and rolled out: the scene the policy's data was "
        "recorded in (default; its policy.json says which) or the task's default scene",
    )
    p.add_argument(
        "--mode",
        choices=MODE_CHOICES,
        default="sample",
        help="mixture at low noise: sample a mode by its weight, or take the likeliest",
    )
    p.add_argument(
        "--chunking",
        choices=CHUNKINGS,
        default="ensemble",
        help="a chunked policy (K > 1): temporal ensembling of the K predictions that cover "
        "each step (default), or a receding horizon",
    )
    p.add_argument(
        "--execute",
        type=int,
        default=0,
        help="receding horizon: actions of each chunk executed before predicting again "
        "(default: the whole chunk)",
    )
    p.add_argument(
        "--component",
        choices=COMPONENT_CHOICES,
        default=ChunkExecution().component,
        help="a chunked mixture: each prediction's component drawn by --mode (drawn), the one "
        "nearest the plan the earlier chunks committed (nearest), or the first prediction's "
        "for the whole rollout (first); default %(default)s",
    )
    p.add_argument(
        "--horizon", type=int, default=HORIZON, help=f"most policy steps per rollout ({HORIZON})"
    )
    p.add_argument("--video", type=Path, default=None, help="write an MP4 per rollout here")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace the videos an earlier evaluation left in --video",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="results file (default CKPT/eval.json, CKPT/eval_table.json for --start table)",
    )
    p.set_defaults(func=run, kept=kept)


def kept(args: argparse.Namespace) -> str:
    """What an interrupted ``eval`` leaves (the CLI's Ctrl-C line)."""
    out = args.out or args.ckpt / DEFAULT_OUT[args.start]
    videos = f"; the videos of finished rollouts are in {args.video}" if args.video else ""
    return f"{out} is left as it was (results are written at the end){videos}"


def _settings(args: argparse.Namespace):
    from pvp.errors import ConfigError
    from pvp.evaluation.report import EvalSettings
    from pvp.evaluation.rollout import RolloutConfig

    if not 1 <= args.horizon <= 10_000:
        raise ConfigError(f"--horizon must be in [1, 10000], got {args.horizon}")
    rollout = RolloutConfig(horizon=args.horizon)
    chunking = ChunkExecution(args.chunking, execute=args.execute, component=args.component)
    return EvalSettings(
        args.rollouts, args.start, args.seed, args.mode, rollout, chunking, args.scene
    )


def _scene(meta, choice: str):
    """The scene of the evaluation: the data's (when its policy.json names one) or the
    task's default (None)."""
    from pvp.sim.config_json import scene_from_json

    if choice == "default" or meta.scene is None:
        return None
    return scene_from_json(meta.scene)


def _check_out(out: Path, settings) -> None:
    from pvp.errors import OutputError
    from pvp.evaluation.report import holds_other_evaluation

    if holds_other_evaluation(out, settings):
        raise OutputError(f"{out} holds an evaluation with other settings; pass another --out")
    if not out.parent.is_dir():
        raise OutputError(f"cannot write {out}: {out.parent} is not a folder")
    from workbench.output import check_writable_dir

    # Before the rollouts: the results are written after the last one.
    check_writable_dir(out.parent, option=f"--out {out}: its folder")


def check_video_dir(folder: Path, rollouts: int, force: bool) -> None:
    """Refuse, before any rollout, a --video folder that cannot be written or that holds an
    earlier evaluation's videos of these starts (unless ``force``).

    Raises:
        OutputError: The folder cannot be written, or holds those videos without ``force``.
    """
    from pvp.errors import OutputError
    from pvp.evaluation.video import video_name
    from workbench.output import check_writable_dir

    if folder.is_dir() and not force:
        taken = [video_name(i) for i in range(rollouts) if (folder / video_name(i)).exists()]
        if taken:
            more = f" and {len(taken) - 3} more" if len(taken) > 3 else ""
            raise OutputError(
                f"--video {folder} already holds {', '.join(taken[:3])}{more} of an earlier "
                "evaluation; pass --force to replace them or choose another --video"
            )
    check_writable_dir(folder, option="--video")


def run(args: argparse.Namespace) -> int:
    """Evaluate with a progress bar; write the results file; print the summary."""
    from pvp.evaluation.evaluate import summarize_rollouts
    from pvp.evaluation.report import eval_report, write_eval
    from pvp.evaluation.video import VideoFolder
    from pvp.policy.runner import LearnedPolicy

    settings = _settings(args)
    # a bad checkpoint fails here
    policy, meta = LearnedPolicy.load(args.ckpt, args.mode, settings.chunking)
    check_kind(meta.task, args.start)
    scene = _scene(meta, args.scene)
    out = args.out or args.ckpt / DEFAULT_OUT[args.start]
    _check_out(out, settings)
    t0 = time.perf_counter()
    with contextlib.ExitStack() as held:
        if args.video is not None:
            check_video_dir(args.video, args.rollouts, args.force)
            # Held from here to the end: no other evaluation writes there meanwhile.
            folder = held.enter_context(VideoFolder(args.video))
            if folder.removed:
                log.info("removed %d videos a killed evaluation left", len(folder.removed))
        records = _roll_out(args, policy, meta.task, settings, scene)
    seconds = time.perf_counter() - t0
    write_eval(out, eval_report(args.ckpt, meta, settings, records, seconds))
    _print_table(records, summarize_rollouts(records), out, seconds)
    return 0


def _roll_out(args: argparse.Namespace, policy, task: str, settings, scene):
    """Draw the starts and roll the policy out from each, under a progress bar."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from pvp.evaluation.evaluate import evaluate
    from pvp.evaluation.starts import make_starts

    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn())
    with Progress(*columns, TextColumn("{task.fields[info]}")) as progress:
        bar = progress.add_task("starts", total=args.rollouts, info="")
        starts = make_starts(
            task,
            args.rollouts,
            args.seed,
            lambda n: progress.update(bar, completed=n),
            kind=args.start,
            scene=scene,
        )
        progress.update(bar, description="rollouts", completed=0)
        done = []

        def on_rollout(record) -> None:
            done.append(record.success)
            progress.update(bar, completed=len(done), info=f"{sum(done)} placed")

        return evaluate(policy, task, starts, settings.rollout, args.video, on_rollout)


def _print_table(records, summary, out: Path, seconds: float) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{summary.successes}/{summary.rollouts} placed")
    for column in ("start", "object", "from", "placed in", "steps", "failure"):
        table.add_column(column)
    for r in records:
        placed = r.target if r.success else "-"
        table.add_row(
            str(r.index), r.object_name, r.home, placed, str(r.steps), str(r.failure or "")
        )
    console = Console()
    console.print(table)
    modes = ", ".join(f"{k} {v}" for k, v in summary.failures.items() if v) or "none"
    console.print(
        f"success {100 * summary.success_rate:.1f}% ({summary.successes}/{summary.rollouts}), "
        f"{summary.own_target} back in their own slot; failures: {modes}; "
        f"{success_steps_words(summary)}; {seconds:.0f} s; written to {out}"
    )


def success_steps_words(summary: EvalSummary) -> str:
    """The successes' length as the summary line says it (no mean of nothing)."""
    if not summary.successes:
        return "no successes to measure steps on"
    return f"steps of successes {summary.steps_mean:.2f} +- {summary.steps_std:.2f}"
