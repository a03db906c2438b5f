"""``pvp-workbench teach``: record kinesthetic demonstrations in the browser, or headless."""

from __future__ import annotations

import argparse
import logging
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from pvp.errors import ConfigError, DatasetError
from pvp.tasks import DEFAULT_TASK, TEACHABLE_TASKS
from pvp.words import counted
from workbench.address import VIEW_HOST, VIEW_PORT
from workbench.cli.collect import add_coverage_arguments
from workbench.cli.workers import add_worker_arguments, collection_executor, running
from workbench.output import written_so_far
from workbench.scene_options import add_scene_arguments, scene_config

if TYPE_CHECKING:
    from pvp.collection.config import CollectionConfig

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``teach`` sub-command."""
    p = sub.add_parser(
        "teach",
        help="teach placing demos by dragging the arm in the browser (or a simulated teacher)",
        description=(
            "Interactive: start a viser view of the scene on --host:--port, drag the TCP handle "
            "to guide the arm (mink IK), and record demos with the Record / Stop and save "
            "buttons. --simulated: a simulated teacher records --episodes demos headless. "
            "Demos go to --out (HDF5, source kinesthetic)."
        ),
    )
    p.add_argument("--task", choices=TEACHABLE_TASKS, default=DEFAULT_TASK, help="the scene")
    p.add_argument("--out", type=Path, required=True, help="dataset file to write (.hdf5)")
    p.add_argument("--host", default=VIEW_HOST, help="address to serve on (default loopback)")
    p.add_argument("--port", type=int, default=VIEW_PORT, help="port of the browser view")
    p.add_argument("--simulated", action="store_true", help="headless simulated teacher")
    p.add_argument("--episodes", type=int, default=32, help="demos to record with --simulated")
    p.add_argument("--seed", type=int, default=0, help="seed of clearance noise and teacher")
    p.add_argument("--resume", action="store_true", help="append to an existing --out")
    add_worker_arguments(p, "one per CPU core, with --simulated")
    add_coverage_arguments(p)
    add_scene_arguments(p)
    p.set_defaults(func=run, kept=kept)


def kept(args: argparse.Namespace) -> str:
    """What an interrupted ``teach`` leaves (the CLI's Ctrl-C line)."""
    from workbench.output import dataset_kept

    return dataset_kept(args.out, "demo")


def _check_out(args: argparse.Namespace) -> None:
    from workbench.output import check_dataset_name

    out: Path = args.out
    check_dataset_name(out)
    if out.exists() and not args.resume:
        raise DatasetError(f"{out} already exists; pass --resume to append or choose another --out")
    if out.exists() and out.is_dir():
        raise DatasetError(f"--out {out} is a folder; pass a file path such as data/human.hdf5")
    if out.parent.is_dir() and not args.simulated:
        from pvp.locks import OutputLock, dataset_lock_file

        # The view's writer locks the file at its first save; a run writing the file now
        # is refused here, before anyone records a demo that could not be saved.
        OutputLock(dataset_lock_file(out), str(out)).release()


def pick_up_config(args: argparse.Namespace) -> CollectionConfig:
    """The pick-up's settings: the scene variant and, with --simulated, the coverage."""
    from pvp.collection.config import DEFAULT_SCHEDULE, CollectionConfig

    if not args.simulated and (args.schedule is not None or args.shuffle_every):
        raise ConfigError(
            "--schedule and --shuffle-every choose the simulated teacher's starts; add "
            "--simulated, or leave them out (in the browser you choose the plate and slot)"
        )
    return CollectionConfig(
        task=args.task,
        seed=args.seed,
        schedule=args.schedule or DEFAULT_SCHEDULE,
        shuffle_every=args.shuffle_every,
        scene=scene_config(args, args.task),
    )


def run(args: argparse.Namespace) -> int:
    """Dispatch to the simulated or the interactive teacher."""
    cfg = pick_up_config(args)  # every setting, the seed too, before anything is written
    _check_out(args)
    if args.simulated:
        return _run_simulated(args, cfg)
    from workbench.server import check_address

    check_address(args.host, args.port)
    return _run_interactive(args, cfg)


def _run_simulated(args: argparse.Namespace, cfg: CollectionConfig) -> int:
    from pvp.collection.chunks import CHUNK_EPISODES
    from pvp.collection.run import check_episodes
    from pvp.dataset import DatasetWriter, format_summary, summarize
    from teleop.start import teaching_meta

    check_episodes(args.episodes)
    held, _ = written_so_far(args.out, args.resume)
    if held >= args.episodes:
        print(f"{args.out} already holds {counted(held, 'demo')}")
        return 0
    # The workers (or the Ray cluster) first: a bad --workers or an unreachable --ray is
    # refused before the writer makes the file.
    chunks = -(-(args.episodes - held) // CHUNK_EPISODES)
    meta = teaching_meta("simulated", cfg)
    with (
        running(collection_executor(args, chunks)) as executor,
        DatasetWriter(args.out, meta, args.resume) as writer,
    ):
        stats = _teach_with_progress(args, cfg, writer, args.episodes - writer.episodes, executor)
    print(
        f"saved {counted(stats.saved, 'demo')}, "
        f"{counted(stats.failed, 'failed placement')} discarded (teacher: simulated)"
    )
    print(format_summary(summarize(args.out)))
    return 0


def _teach_with_progress(args: argparse.Namespace, cfg, writer, wanted: int, executor):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from teleop.teach_run import teach_simulated_chunks

    columns = (
        TextColumn("[bold]simulated teacher"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[failed]} failed"),
        TimeElapsedColumn(),
    )
    with Progress(*columns) as progress:
        bar = progress.add_task("teach", total=wanted, failed=0)

        def on_attempt(saved: int, failed: int, _total: int) -> None:
            progress.update(bar, completed=saved, failed=failed)

        # A resumed file continues with fresh randomness derived from where it stopped.
        return teach_simulated_chunks(
            writer, args.episodes, args.seed, args.task, executor, on_attempt, cfg
        )


def _run_interactive(args: argparse.Namespace, cfg: CollectionConfig) -> int:
    from pvp.seeding import SeedTree
    from pvp.sim.scene import build_scene
    from teleop.start import teaching_meta
    from workbench.server import server_on_loopback, stop_server
    from workbench.teach_app import TeachApp
    from workbench.teach_view import TeachView

    # A resumed file continues with fresh randomness derived from where it stopped.
    streams = SeedTree(args.seed).teaching(*written_so_far(args.out, args.resume))
    scene = build_scene(cfg.scene)
    plates = [n for n, o in scene.objects.items() if o.category == "plate"]
    server = server_on_loopback(args.host, args.port)  # PortInUseError: one line, exit 2
    stop = threading.Event()
    try:
        tcp = scene.tcp_pose()
        view = TeachView(
            server, scene.model, plates, [s.name for s in scene.slots], tcp_position=tcp[:3, 3]
        )
        meta = teaching_meta("human", cfg)
        app = TeachApp(scene, view, args.out, meta, resume=args.resume, streams=streams)
        thread = threading.Thread(target=app.run, args=(stop,), name="sim", daemon=True)
        thread.start()
        print(f"teach view: http://{args.host}:{server.get_port()}  (Ctrl-C to quit)")
        print(f"demos are saved to {args.out}")
        try:
            while thread.is_alive():
                time.sleep(0.2)
        except KeyboardInterrupt:
            # Ctrl-C is how the view is quit: the app ends and lets go of the file, then the
            # interrupt line says what the file keeps (a resumed file's demos too), exit 130.
            stop.set()
            thread.join(timeout=5)
            raise
        thread.join(timeout=5)
        if app.error is not None:
            raise app.error
        print(f"{counted(app.saved, 'demo')} saved to {args.out}")
    finally:
        stop.set()
        stop_server(server)
    return 0
