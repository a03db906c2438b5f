"""The Collect tab's work: PvP collection into a dataset, optionally watched in the browser."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from pvp.collection.config import CollectionConfig
from workbench.address import VIEW_HOST
from workbench.tui.jobs import Job


@dataclass(frozen=True)
class CollectSettings:
    """What the Collect tab runs.

    Attributes:
        config: The collection's settings (ablation, task, query, noise, seed).
        episodes: Episodes the file should hold.
        out: The dataset file.
        resume: Continue an existing file.
        watch_port: Serve the watch view on this loopback port (None: no view).
    """

    config: CollectionConfig
    episodes: int
    out: Path
    resume: bool
    watch_port: int | None


@dataclass(frozen=True)
class CollectProgress:
    """Totals after a cycle.

    Attributes:
        episodes: Episodes in the file.
        wanted: Episodes the file should hold.
        interventions: Interventions counted in the file.
        regrasps: TR regrasps of this run.
        misses: Grasps that lifted nothing (retried).
        per_minute: Episodes this run wrote per minute of its wall time.
    """

    episodes: int
    wanted: int
    interventions: int
    regrasps: int
    misses: int
    per_minute: float


@dataclass(frozen=True)
class WatchStarted:
    """The watch view is up at ``url``."""

    url: str


def run_collection(job: Job, settings: CollectSettings) -> CollectProgress:
    """Collect until the file holds the episodes wanted; cancelling stops between cycles.

    Every finished episode is already durable in the file when the job stops.
    """
    from pvp.collection.run import collect
    from workbench.server import server_on_loopback, stop_server

    server = None
    if settings.watch_port is not None:
        server = server_on_loopback(VIEW_HOST, settings.watch_port)  # a taken port fails here
        job.report(WatchStarted(f"http://{VIEW_HOST}:{server.get_port()}"))
    view = None
    t0 = time.perf_counter()

    def on_start(bundle) -> None:
        nonlocal view
        if server is not None:
            from workbench.watch_view import WatchView, attach

            view = WatchView(server, bundle.scene.model)
            attach(view, bundle)

    def on_cycle(_result, stats) -> None:
        if view is not None:
            view.set_status(f"{stats.episodes}/{settings.episodes} episodes")
        job.report(_progress(stats, settings.episodes, t0))

    try:
        stats = collect(
            settings.config,
            settings.episodes,
            settings.out,
            resume=settings.resume,
            on_cycle=on_cycle,
            on_start=on_start,
        )
    finally:
        if server is not None:
            stop_server(server)
    return _progress(stats, settings.episodes, t0)


def _progress(stats, wanted: int, t0: float) -> CollectProgress:
    minutes = (time.perf_counter() - t0) / 60.0
    rate = len(stats.lengths) / minutes if minutes > 0 else 0.0
    return CollectProgress(
        stats.episodes, wanted, stats.interventions, stats.regrasps, stats.misses, rate
    )
