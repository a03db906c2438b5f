"""``pvp-workbench collect``: autonomous PvP collection into an HDF5 dataset."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from pvp.collection.config import ABLATIONS, DEFAULT_SCHEDULE, SCHEDULES, CollectionConfig
from pvp.sim.config import DEPTH_MODELS, CameraConfig, SceneConfig
from pvp.tasks import DEFAULT_TASK, TASKS
from pvp.words import counted
from workbench.address import VIEW_HOST, VIEW_PORT
from workbench.cli.workers import add_worker_arguments, collection_executor, running
from workbench.scene_options import add_scene_arguments, scene_config


def add_collection_arguments(p: argparse.ArgumentParser) -> None:
    """Options shared by ``collect`` and ``ablate``."""
    p.add_argument(
        "--task", choices=TASKS, default=DEFAULT_TASK, help=f"scene (default {DEFAULT_TASK})"
    )
    p.add_argument(
        "--query",
        type=_query,
        default=None,  # the task's default (CollectionConfig takes None or "" for it)
        help='objects to collect with, e.g. "plates", "green plate", "bowl and mug" '
        "(default: plates on dishrack, objects on table)",
    )
    p.add_argument("--noise", action="store_true", help="noise-augment the place poses")
    p.add_argument("--seed", type=int, default=0, help="seed of every random choice")
    p.add_argument(
        "--depth-model",
        choices=DEPTH_MODELS,
        default=CameraConfig().depth_model,
        help="how the scene camera senses depth: stereo (an active stereo camera: error "
        "growing with distance squared, flying pixels, holes), pixel-noise (independent "
        "2 mm noise on every pixel) or ideal (default stereo)",
    )
    add_worker_arguments(p, "one per CPU core; the same seed gives the same episodes with any")
    add_coverage_arguments(p)
    add_scene_arguments(p)


def collection_scene_config(args: argparse.Namespace) -> SceneConfig:
    """The world the shared options describe: the task's scene with the rack options, seen
    with ``--depth-model``."""
    scene = scene_config(args, args.task)
    return dataclasses.replace(scene, camera=CameraConfig(depth_model=args.depth_model))


def add_coverage_arguments(p: argparse.ArgumentParser) -> None:
    """``--schedule`` and ``--shuffle-every``: which object each episode comes from, and how
    often the rack is rearranged (``collect``, ``ablate``, ``teach --simulated``)."""
    p.add_argument(
        "--schedule",
        choices=SCHEDULES,
        default=None,  # left out: the collection's default; given, even as best, it is asked for
        help="best: the planner's pick among the grasps on all the objects the query names; "
        "round-robin: those objects in turn, one episode each (default round-robin)",
    )
    p.add_argument(
        "--shuffle-every",
        type=int,
        default=0,
        metavar="K",
        help="every K episodes re-stand the plates in a random arrangement of the slots "
        "(default 0: never)",
    )


def collection_config(args: argparse.Namespace, **settings) -> CollectionConfig:
    """The run's settings from the shared options, with ``settings`` (e.g. the ablation)."""
    return CollectionConfig(
        task=args.task,
        query=args.query,
        noise=args.noise,
        seed=args.seed,
        schedule=args.schedule or DEFAULT_SCHEDULE,
        shuffle_every=args.shuffle_every,
        scene=collection_scene_config(args),
        **settings,
    )


def _query(text: str) -> str:
    """``--query``: left out it means the task's default; given, it must name something."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            "is empty: name the objects to collect with, e.g. 'plates', or leave --query out "
            "for the task's default"
        )
    return text


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``collect`` sub-command."""
    p = sub.add_parser(
        "collect",
        help="collect place demonstrations autonomously by reversing grasps (PvP)",
        description=(
            "Plan a grasp from the scene camera, grasp (compliantly, with tactile regrasps), "
            "retrieve to a sampled clearance pose, reverse the retrieval into place actions and "
            "record their rollout, until --out holds --episodes episodes."
        ),
    )
    p.add_argument("--episodes", type=int, default=128, help="episodes wanted in the file")
    p.add_argument("--out", type=Path, required=True, help="HDF5 file to write")
    p.add_argument(
        "--ablation",
        choices=ABLATIONS,
        default="ccg+tr",
        help="naive: stiff, no regrasp; ccg: compliant closing; ccg+tr: and tactile regrasps",
    )
    p.add_argument("--resume", action="store_true", help="continue --out to --episodes")
    add_collection_arguments(p)
    p.add_argument(
        "--view", action="store_true", help="watch the collection live in a browser (viser)"
    )
    p.add_argument("--host", default=VIEW_HOST, help="address the view binds (--view)")
    p.add_argument("--port", type=int, default=VIEW_PORT, help="port of the view (--view)")
    p.set_defaults(func=run, kept=kept)


def run(args: argparse.Namespace) -> int:
    """Collect with a progress bar; print a summary. With --view, the view stays up after the
    run, showing its final scene, until Ctrl-C."""
    from pvp.collection.run import check_episodes
    from pvp.errors import ConfigError
    from workbench.output import check_dataset_name

    check_episodes(args.episodes)
    check_dataset_name(args.out)
    cfg = collection_config(args, ablation=args.ablation)  # checked before a view starts
    if not args.view:
        return _collect(args, cfg, None)
    if args.workers not in (None, 1) or args.ray is not None:
        raise ConfigError("--view watches one collector: leave out --workers and --ray")
    from workbench.server import server_on_loopback, stop_server

    server = server_on_loopback(args.host, args.port)  # a bad address fails here, exit 2
    print(f"watching at http://{args.host}:{server.get_port()}")
    try:
        _collect(args, cfg, server)
        _keep_view_up(args)
    finally:
        stop_server(server)
    return 0


def kept(args: argparse.Namespace) -> str:
    """What an interrupted ``collect`` leaves (the CLI's Ctrl-C line)."""
    from workbench.output import dataset_kept

    return dataset_kept(args.out, "episode")


def _keep_view_up(args: argparse.Namespace) -> None:
    """Leave the final scene in the browser until Ctrl-C, the normal end of a watched run."""
    print(f"collection finished; the view stays up until Ctrl-C ({args.out} is complete)")
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass


def _collect(args: argparse.Namespace, cfg, server) -> int:
    from pvp.collection.chunks import CHUNK_EPISODES

    chunks = -(-args.episodes // CHUNK_EPISODES)
    with running(None if server is not None else collection_executor(args, chunks)) as pool:
        return _collect_on(args, cfg, server, pool)


def _collect_on(args: argparse.Namespace, cfg, server, executor) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from pvp.collection.run import collect

    t0 = time.perf_counter()
    view = None
    with Progress(
        TextColumn("[bold]collect"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        transient=False,
    ) as progress:
        bar = progress.add_task("collect", total=args.episodes, info="starting")

        def on_cycle(result, stats) -> None:
            minutes = (time.perf_counter() - t0) / 60.0
            rate = (len(stats.lengths) / minutes) if minutes > 0 else 0.0
            info = (
                f"interventions {stats.interventions}  regrasps {stats.regrasps}  "
                f"misses {stats.misses}  {rate:.1f} episodes/min"
            )
            progress.update(bar, completed=stats.episodes, info=info)
            if view is not None:
                view.set_status(f"{stats.episodes}/{args.episodes} episodes; {info}")

        def on_start(bundle) -> None:
            nonlocal view
            if server is not None:
                from workbench.watch_view import WatchView, attach

                view = WatchView(server, bundle.scene.model)
                attach(view, bundle)

        try:
            stats = collect(
                cfg,
                args.episodes,
                args.out,
                args.resume,
                on_cycle=on_cycle,
                on_start=None if executor is not None else on_start,
                executor=executor,
            )
        except BaseException as exc:
            if view is not None:
                view.set_status(f"collection stopped: {_first_line(exc)}")
            raise
    summary = (
        f"{args.out}: {counted(stats.episodes, 'episode')}, "
        f"{counted(stats.interventions, 'intervention')}, {counted(stats.regrasps, 'regrasp')}, "
        f"{counted(stats.misses, 'miss', 'misses')} in {counted(stats.cycles, 'cycle')} "
        f"({time.perf_counter() - t0:.0f} s, "
        f"{counted(1 if executor is None else executor.workers, 'worker')})"
    )
    if view is not None:
        view.set_status(f"collection finished: {summary}; the view stays up until Ctrl-C")
    print(summary)
    return 0


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else "interrupted"
