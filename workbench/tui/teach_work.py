"""The Teach tab's work: the browser teach view and the simulated teacher, each on its thread."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pvp.tasks import TEACHABLE_TASKS
from workbench.tui.jobs import Job

if TYPE_CHECKING:  # the teach app loads MuJoCo, mink and viser: in the job, not at start-up
    from pvp.dataset import DatasetMeta
    from workbench.tui.teach_counting import CountingTeachApp

TASK = TEACHABLE_TASKS[0]  # the teach view's only scene, as for ``pvp-workbench teach``


@dataclass(frozen=True)
class TeachSettings:
    """What the Teach tab starts.

    Attributes:
        out: Dataset file the demos go to.
        host: Address the browser view binds (loopback).
        port: Its port.
        resume: Append to an existing ``out``.
        seed: Seed of the resets' clearance noise (and of the simulated teacher).
        demos: Demos the file should hold after a simulated-teacher run.
    """

    out: Path
    host: str
    port: int
    resume: bool
    seed: int
    demos: int


@dataclass(frozen=True)
class ViewStarted:
    """The browser view is up: its URL and the app behind it (read for the status)."""

    url: str
    app: CountingTeachApp


@dataclass(frozen=True)
class TeachResult:
    """How a teaching job ended: demos written (and, for the view, dropped)."""

    saved: int
    discarded: int
    failed: int = 0


@dataclass(frozen=True)
class TeacherProgress:
    """The simulated teacher after an attempt."""

    in_file: int
    wanted: int
    failed: int


def teach_meta(teacher: str, seed: int) -> DatasetMeta:
    """The dataset settings ``pvp-workbench teach`` writes with its default scene and
    schedule (so either can resume the file)."""
    from pvp.collection.config import CollectionConfig
    from teleop.start import teaching_meta

    return teaching_meta(teacher, CollectionConfig(task=TASK, seed=seed))


def teaching_streams(settings: TeachSettings):
    """The run's teaching streams, as ``pvp-workbench teach`` draws them: a resumed file goes
    on with fresh randomness derived from what it already holds."""
    from pvp.seeding import SeedTree
    from workbench.output import written_so_far

    return SeedTree(settings.seed).teaching(*written_so_far(settings.out, settings.resume))


def run_teach_view(job: Job, settings: TeachSettings) -> TeachResult:
    """Serve the teach view until the job is cancelled; demos are saved as the person saves."""
    from pvp.sim.scene import build_scene
    from workbench.server import server_on_loopback, stop_server
    from workbench.teach_view import TeachView
    from workbench.tui.teach_counting import CountingTeachApp

    scene = build_scene()
    plates = [n for n, o in scene.objects.items() if o.category == "plate"]
    server = server_on_loopback(settings.host, settings.port)  # a taken port fails here
    try:
        tcp = scene.tcp_pose()
        slots = [s.name for s in scene.slots]
        view = TeachView(server, scene.model, plates, slots, tcp_position=tcp[:3, 3])
        meta = teach_meta("human", settings.seed)
        streams = teaching_streams(settings)
        app = CountingTeachApp(scene, view, settings.out, meta, settings.resume, streams)
        job.report(ViewStarted(f"http://{settings.host}:{server.get_port()}", app))
        app.run(job.stop)  # returns once the job is cancelled
        if app.error is not None:
            raise app.error
        return TeachResult(app.saved, app.discarded)
    finally:
        stop_server(server)


def run_simulated_teacher(job: Job, settings: TeachSettings) -> TeachResult:
    """Let the simulated teacher record demos until the file holds ``settings.demos``."""
    from pvp.dataset import DatasetWriter
    from teleop.teach_run import teach_simulated_chunks

    meta = teach_meta("simulated", settings.seed)
    # Closed when the job ends, however it ends: the app lives on, and so would the file's lock.
    with DatasetWriter(settings.out, meta, settings.resume) as writer:
        before = writer.episodes
        if settings.demos - before <= 0:
            return TeachResult(0, 0)
        job.report(TeacherProgress(before, settings.demos, 0))

        def on_attempt(saved: int, failed: int, _wanted: int) -> None:
            job.report(TeacherProgress(before + saved, settings.demos, failed))

        # Here, on this thread: the scene's cameras hold EGL contexts made on the thread that
        # uses them.
        stats = teach_simulated_chunks(
            writer, settings.demos, settings.seed, TASK, None, on_attempt
        )
    return TeachResult(stats.saved, 0, stats.failed)
