"""A simulated-teacher run cut into chunks of demos that workers record independently.

As for PvP collection (``pvp.collection.chunks``): chunk ``j`` draws from its own teaching
streams (``SeedTree.teaching(..., chunk=j)``) and every attempt starts from a reset scene, so
a chunk's demos depend on the seed, where the file stood and ``j`` alone. The parent writes
the chunks in order: the same seed gives the same file with any number of workers.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from pvp.collection.bundle import SimBundle
from pvp.collection.chunks import CHUNK_EPISODES, chunk_spans
from pvp.collection.config import CollectionConfig
from pvp.dataset import AttrValue, DatasetWriter, EpisodeData
from pvp.executor import Executor, WorkerCache, in_order
from pvp.seeding import SeedTree
from pvp.tasks import DEFAULT_TASK
from pvp.words import counted
from teleop.errors import TeachingStalled
from teleop.simulated_teacher import CollectionStats, collect_simulated
from teleop.start import teaching_bundle


@dataclass(frozen=True)
class TeachChunk:
    """One worker job: ``episodes`` demos of the simulated teacher on chunk ``index``'s streams.

    Attributes:
        task: The scene.
        seed: The run's seed.
        index: The chunk's number in its run, from 0.
        episodes: Demos wanted.
        origin: (demos, interventions) in the file when the run started.
        cfg: The pick-up's settings (scene variant, schedule, rack arrangements); None: the
            task's defaults with the run's seed.
        first_episode: The file's demo the chunk's first one becomes: where its schedule
            starts.
    """

    task: str
    seed: int
    index: int
    episodes: int
    origin: tuple[int, int]
    cfg: CollectionConfig | None = None
    first_episode: int = 0

    @property
    def pick_up(self) -> CollectionConfig:
        """The settings the chunk's starts are picked up with."""
        return (
            self.cfg if self.cfg is not None else CollectionConfig(task=self.task, seed=self.seed)
        )


@dataclass(frozen=True)
class TeachChunkResult:
    """What a worker recorded: the writes in order (a demo, or None for a failed placement),
    its counts, and why it gave up (None when it recorded every demo)."""

    writes: tuple[EpisodeData | None, ...]
    stats: CollectionStats
    stalled: str | None


class EpisodeLog:
    """Keeps a chunk's writes in memory, in order, where a worker has no dataset to write."""

    path = "the chunk"

    def __init__(self) -> None:
        self.writes: list[EpisodeData | None] = []
        self.episodes = 0

    def add_episode(
        self, episode: EpisodeData, extra_attrs: dict[str, AttrValue] | None = None
    ) -> int:
        attrs = episode.attrs.replaced(extra_attrs or {})
        self.writes.append(EpisodeData(episode.actions, episode.states, episode.obs, attrs))
        self.episodes += 1
        return self.episodes - 1

    def add_intervention(self) -> int:
        self.writes.append(None)
        return sum(w is None for w in self.writes)


def plan_teach_chunks(
    task: str,
    seed: int,
    episodes: int,
    origin: tuple[int, int],
    cfg: CollectionConfig | None = None,
) -> list[TeachChunk]:
    """The chunks that take a file from ``origin`` to ``episodes`` demos."""
    spans = chunk_spans(episodes, origin[0], CHUNK_EPISODES)
    return [TeachChunk(task, seed, j, n, origin, cfg, first) for j, (n, first) in enumerate(spans)]


def _record(bundle: SimBundle, chunk: TeachChunk, writer, on_attempt=None) -> CollectionStats:
    streams = SeedTree(chunk.seed).teaching(*chunk.origin, chunk=chunk.index)
    bundle.restart(streams.pick_up)
    return collect_simulated(
        bundle,
        writer,
        chunk.episodes,
        streams.teacher,
        on_attempt=on_attempt,
        first_episode=chunk.first_episode,
    )


_bundles = WorkerCache(size=2)  # a teaching run has one scene; a second spares a rebuild


def run_teach_chunk(chunk: TeachChunk) -> TeachChunkResult:
    """The executor's job: one chunk, on this process's scene for the task and seed."""
    key = json.dumps(chunk.pick_up.to_json_dict(), sort_keys=True)
    bundle = _bundles.get(
        key, lambda: teaching_bundle(SeedTree(chunk.seed).teaching(), cfg=chunk.pick_up)
    )
    log = EpisodeLog()
    try:
        stats = _record(bundle, chunk, log)
        stalled = None
    except TeachingStalled as exc:
        lengths = tuple(w.num_samples for w in log.writes if w is not None)
        failed = len(log.writes) - len(lengths)
        stats, stalled = CollectionStats(len(lengths), failed, 0, lengths), exc.reason
    return TeachChunkResult(tuple(log.writes), stats, stalled)


def teach_simulated_chunks(
    writer: DatasetWriter,
    episodes: int,
    seed: int,
    task: str = DEFAULT_TASK,
    executor: Executor | None = None,
    on_attempt: Callable[[int, int, int], None] | None = None,
    cfg: CollectionConfig | None = None,
) -> CollectionStats:
    """Extend ``writer``'s file to ``episodes`` simulated-teacher demos, chunk by chunk: here
    (reporting every attempt) or on ``executor``'s workers (reporting every chunk); ``cfg``:
    the pick-up's settings (None: the task's defaults with ``seed``).

    Raises:
        TeachingStalled: A chunk gave up; the demos before it are in the file.
    """
    origin = (writer.episodes, writer.interventions)
    chunks = plan_teach_chunks(task, seed, episodes, origin, cfg)
    if executor is None:
        return _record_here(writer, chunks, task, on_attempt)
    total = CollectionStats(0, 0, 0, ())
    wanted = sum(c.episodes for c in chunks)
    for result in _ordered(executor, chunks):
        for episode in result.writes:
            if episode is None:
                writer.add_intervention()
            else:
                writer.add_episode(episode)
        total = _sum(total, result.stats)
        if on_attempt is not None:
            on_attempt(total.saved, total.failed, wanted)
        if result.stalled is not None:
            raise TeachingStalled(result.stalled, _kept(writer))
    return total


def _ordered(executor: Executor, chunks: list[TeachChunk]) -> Iterator[TeachChunkResult]:
    return in_order(executor.run(run_teach_chunk, chunks))


def _record_here(writer, chunks, task, on_attempt) -> CollectionStats:
    total = CollectionStats(0, 0, 0, ())
    wanted = sum(c.episodes for c in chunks)
    if not chunks:
        return total
    first = chunks[0]
    with teaching_bundle(SeedTree(first.seed).teaching(), cfg=first.pick_up) as bundle:
        for chunk in chunks:
            done = total

            def report(saved: int, failed: int, _n: int, done=done) -> None:
                if on_attempt is not None:
                    on_attempt(done.saved + saved, done.failed + failed, wanted)

            total = _sum(total, _record(bundle, chunk, writer, report))
    return total


def _sum(a: CollectionStats, b: CollectionStats) -> CollectionStats:
    return CollectionStats(
        a.saved + b.saved,
        a.failed + b.failed,
        a.setup_failures + b.setup_failures,
        a.lengths + b.lengths,
    )


def _kept(writer: DatasetWriter) -> str:
    return (
        f"{writer.path} keeps {counted(writer.episodes, 'demo')}; rerun with --resume to continue"
    )
