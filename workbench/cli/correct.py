"""``pvp-workbench correct``: correct a policy's failing rollouts, and record the corrections."""

from __future__ import annotations

import argparse
import threading
import time
from collections import Counter
from pathlib import Path

from pvp.errors import ConfigError, DatasetError
from pvp.timing import HORIZON
from pvp.words import counted
from workbench.address import VIEW_HOST, VIEW_PORT


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``correct`` sub-command."""
    p = sub.add_parser(
        "correct",
        help="roll a policy out and correct it where it goes wrong (HG-DAgger's data)",
        description=(
            "Play the policy's rollouts from starts of their own (never the evaluation's). "
            "Interactive: serve the correction view on --host:--port, play the rollouts one "
            "after another at the pace of wall time; press Take over (or T) when one goes "
            "wrong, drag the handle to finish the place, then Stop and save. "
            "--simulated: a simulated corrector watches each one and takes over when a rule "
            "a person would follow fires (the gripper about to open away from a free slot, "
            "the plate tilted past the placement limit, no progress for 3 s), then finishes "
            "the place as the simulated teacher does. Every rollout is written to --out "
            "(HDF5, source correction): the policy's steps and the corrector's, marked "
            "step by step in obs/expert, with the takeover step; a rollout the policy "
            "finished alone is written too."
        ),
        epilog=(
            "Train on PvP demos and corrections together with train --data PVP.hdf5 --data "
            "CORRECTIONS.hdf5. See docs/corrections.md."
        ),
    )
    p.add_argument("--ckpt", type=Path, required=True, help="run folder made by train")
    p.add_argument("--out", type=Path, required=True, help="dataset file to write (.hdf5)")
    p.add_argument("--rollouts", type=int, default=16, help="rollouts to run (default 16)")
    p.add_argument("--seed", type=int, default=0, help="seed of the starts and the corrector")
    p.add_argument("--simulated", action="store_true", help="headless simulated corrector")
    p.add_argument("--host", default=VIEW_HOST, help="address to serve on (default loopback)")
    p.add_argument("--port", type=int, default=VIEW_PORT, help="port of the browser view")
    p.add_argument(
        "--horizon", type=int, default=HORIZON, help=f"most policy steps per rollout ({HORIZON})"
    )
    p.add_argument("--resume", action="store_true", help="continue an existing --out")
    p.set_defaults(func=run, kept=kept)


def kept(args: argparse.Namespace) -> str:
    """What an interrupted ``correct`` leaves (the CLI's Ctrl-C line)."""
    from workbench.output import dataset_kept

    return dataset_kept(args.out, "rollout")


def _settings(args: argparse.Namespace, meta, corrector: str = "simulated"):
    from pvp.evaluation.rollout import RolloutConfig
    from teleop.correct_run import CorrectionSettings

    if not 1 <= args.horizon <= 10_000:
        raise ConfigError(f"--horizon must be in [1, 10000], got {args.horizon}")
    policy = (("run", str(args.ckpt)), ("weights_sha256", meta.weights_sha256))
    return CorrectionSettings(
        task=meta.task,
        rollouts=args.rollouts,
        seed=args.seed,
        rollout=RolloutConfig(horizon=args.horizon),
        policy=policy,
        corrector=corrector,
    )


def _check_out(args: argparse.Namespace) -> None:
    from workbench.output import check_dataset_name

    check_dataset_name(args.out)
    if args.out.is_dir():
        raise DatasetError(f"--out {args.out} is a folder; pass a file such as fixes.hdf5")
    if args.out.exists() and not args.resume:
        raise DatasetError(
            f"{args.out} already exists; pass --resume to continue or choose another --out"
        )


def run(args: argparse.Namespace) -> int:
    """Correct the rollouts (in the browser, or with a progress bar); print how often the
    policy needed help."""
    from pvp.dataset import DatasetWriter
    from pvp.policy.runner import LearnedPolicy

    policy, meta = LearnedPolicy.load(args.ckpt)  # a bad checkpoint fails here
    settings = _settings(args, meta, "simulated" if args.simulated else "human")
    _check_out(args)
    if not args.simulated:
        from workbench.server import check_address

        check_address(args.host, args.port)
    with DatasetWriter(args.out, settings.meta(), args.resume) as writer:
        if writer.episodes >= settings.rollouts:
            print(f"{args.out} already holds {counted(writer.episodes, 'rollout')}")
            return 0
        if args.simulated:
            outcomes = _correct_with_progress(policy, writer, settings)
        else:
            outcomes = _correct_in_browser(args, policy, writer, settings)
    _print_summary(outcomes, args.out)
    return 0


def _correct_with_progress(policy, writer, settings):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from teleop.correct_run import collect_corrections

    columns = (
        TextColumn("[bold]corrections"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[taken]} taken over"),
        TimeElapsedColumn(),
    )
    with Progress(*columns) as progress:
        bar = progress.add_task("correct", total=settings.rollouts, taken=0)
        progress.update(bar, completed=writer.episodes)
        taken = []

        def on_outcome(outcome) -> None:
            taken.append(outcome.takeover_step >= 0)
            progress.update(bar, advance=1, taken=sum(taken))

        return collect_corrections(policy, writer, settings, on_outcome)


def _correct_in_browser(args: argparse.Namespace, policy, writer, settings):
    """Serve the correction view until every rollout is written (Ctrl-C: what was saved
    stays, the CLI says so)."""
    from pvp.sim.config import SceneConfig
    from pvp.sim.scene import build_scene
    from workbench.correct_app import CorrectApp
    from workbench.correct_view import CorrectView
    from workbench.server import server_on_loopback, stop_server

    scene = build_scene(SceneConfig(task=settings.task))
    server = server_on_loopback(args.host, args.port)  # PortInUseError: one line, exit 2
    stop = threading.Event()
    try:
        view = CorrectView(server, scene.model, tcp_position=scene.tcp_pose()[:3, 3])
        app = CorrectApp(scene, view, policy, writer, settings)
        thread = threading.Thread(target=app.run, args=(stop,), name="sim", daemon=True)
        thread.start()
        print(f"correction view: http://{args.host}:{server.get_port()}  (Ctrl-C to quit)")
        print(f"rollouts are saved to {args.out}")
        try:
            while thread.is_alive():
                time.sleep(0.2)
        except KeyboardInterrupt:
            # The app ends and lets go of the file; the interrupt line says what it keeps.
            stop.set()
            thread.join(timeout=10)
            raise
        if app.error is not None:
            raise app.error
        return app.outcomes
    finally:
        stop.set()
        stop_server(server)


def _print_summary(outcomes, out: Path) -> None:
    taken = [o for o in outcomes if o.takeover_step >= 0]
    alone = [o for o in outcomes if o.takeover_step < 0]
    triggers = Counter(o.trigger for o in taken)
    why = ", ".join(f"{t} {n}" for t, n in triggers.most_common()) or "none"
    finished = (
        f"the policy finished {len(alone)} alone and placed {sum(o.placed for o in alone)}"
        if alone
        else "the policy finished none alone"
    )
    print(
        f"{len(taken)} of {len(outcomes)} rollouts taken over ({why}), "
        f"{sum(o.placed for o in taken)} of them placed after the correction; {finished}; "
        f"written to {out}"
    )
