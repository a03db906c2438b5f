"""``pvp-workbench train``: behaviour cloning of a placing policy from dataset files."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from pvp.policy.config import DEFAULT_HEAD, GRIPPER_KINDS, HEADS, PRESETS, SEGMENTS, loss_name
from pvp.words import counted


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``train`` sub-command."""
    p = sub.add_parser(
        "train",
        help="train a placing policy (behaviour cloning) on demos of one or more datasets",
        description=(
            "Train a policy that maps four stacked wrist frames to a relative-pose action and a "
            "gripper command, on the first N placed demos of each --data file (or its "
            "mask/<N>_demos), by maximising their likelihood. Several files mix when they share "
            "the task, the scene and the action rate. Writes safetensors weights, policy.json "
            "(settings, normalisation, each file's count and digest, versions) and loss.png to "
            "--out; rerunning the same command resumes from the last checkpoint."
        ),
    )
    p.add_argument(
        "--data",
        action="append",
        required=True,
        metavar="FILE[:N]",
        help="dataset file (.hdf5), with N its training demos (default --demos); repeat to "
        "mix files, e.g. --data pvp.hdf5:32 --data corrections.hdf5:16",
    )
    p.add_argument(
        "--demos", type=int, default=None, help="training demos of a --data given without :N"
    )
    p.add_argument(
        "--segment",
        choices=SEGMENTS,
        default="expert",
        help="steps of a correction that train: the corrector's (expert, HG-DAgger; default) "
        "or all of them",
    )
    p.add_argument(
        "--policy",
        choices=HEADS,
        default=DEFAULT_HEAD,
        help=f"action head (default {DEFAULT_HEAD})",
    )
    p.add_argument(
        "--preset",
        choices=PRESETS,
        default="cpu",
        help="network: cpu (small CNN, 64x64), paper (ResNet18, 128x128), ci (tiny)",
    )
    p.add_argument(
        "--chunk",
        type=int,
        default=None,
        help="actions K the policy predicts from one observation (preset default); "
        "rollouts execute chunks by temporal ensembling",
    )
    p.add_argument(
        "--gripper",
        choices=GRIPPER_KINDS,
        default=None,
        help="the gripper channel: continuous (one more dimension of the head's actions) or "
        "binary (a separate probability of staying closed, trained by cross-entropy); "
        "preset default",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of weights, batches, augmentation")
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help="gradient steps, whatever the demos (preset default; cpu and quick: 1500, "
        "growing in proportion past 64 demos)",
    )
    p.add_argument(
        "--include-unplaced", action="store_true", help="also train on demos that did not place"
    )
    p.add_argument("--out", type=Path, required=True, help="run folder, e.g. runs/pvp32")
    p.set_defaults(func=run, kept=kept)


def _spec(args: argparse.Namespace):
    from pvp.policy.checkpoint import RunSpec
    from pvp.policy.config import preset
    from pvp.policy.sources import parse_data_option

    chosen = preset(args.preset, args.policy)
    network = chosen.network
    if args.chunk is not None:
        network = dataclasses.replace(network, chunk=args.chunk)
    if args.gripper is not None:
        network = dataclasses.replace(network, gripper=args.gripper)
    train = dataclasses.replace(chosen.train, seed=args.seed)
    if args.steps is not None:
        train = dataclasses.replace(train, steps=args.steps, steps_sized_for=0)
    parts = tuple(parse_data_option(text, args.demos) for text in args.data)
    return RunSpec(parts, chosen.name, network, train, args.include_unplaced, args.segment)


def run(args: argparse.Namespace) -> int:
    """Train with a progress bar; print where the policy is."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    from pvp.policy.train import train_policy

    spec = _spec(args)  # bad settings fail here, before anything is read or written
    columns = (
        TextColumn("[bold]train"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeRemainingColumn(),
    )
    with Progress(*columns) as progress:
        bar = progress.add_task("train", total=spec.train.steps, info="loading demos")

        def on_progress(p) -> None:
            val = f"  val {p.val_loss:.3f}" if p.val_loss is not None else ""
            info = f"loss {p.loss:.3f}{val}  {p.samples_per_second:.0f} samples/s"
            progress.update(bar, completed=p.step, info=info)

        result = train_policy(spec, args.out, on_progress=on_progress)
    meta = result.meta
    loss = loss_name(spec.network.head)
    val = f", validation {loss} {meta.val_loss[-1][1]:.3f}" if meta.val_loss else ""
    start = f" (resumed at step {result.resumed_from})" if result.resumed_from else ""
    print(
        f"{args.out}: {meta.step} steps{start} on "
        f"{counted(meta.train_demos, 'demo')}, "
        f"training {loss} {meta.train_loss[-1][1]:.3f}{val}, {meta.seconds:.0f} s"
    )
    return 0


def kept(args: argparse.Namespace) -> str:
    """What an interrupted ``train`` leaves (the CLI's Ctrl-C line)."""
    from pvp.errors import PvpError

    try:
        from pvp.policy.checkpoint import read_meta

        step = read_meta(args.out).step
    except PvpError:
        return f"stopped before the first checkpoint; nothing kept in {args.out}"
    except Exception:  # torch's import was cut short: it does not import again in this process
        return f"the checkpoints written so far stay in {args.out} (rerun to resume)"
    return f"the checkpoint at step {step} is kept in {args.out} (rerun to resume)"
