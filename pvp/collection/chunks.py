"""A collection run cut into chunks of episodes that workers collect independently.

Chunk ``j`` of a run draws from its own streams (``SeedTree.collection(..., chunk=j)``) and
starts from the scene's initial state, so what it yields depends on the settings, the seed,
where the file stood when the run started and ``j`` alone: never on which worker ran it,
how many workers there were, or what that worker ran before. The parent writes the chunks in
order, so the same seed gives the same file with any number of workers.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass

from pvp.executor import WorkerCache
from pvp.seeding import SeedTree

from .bundle import SimBundle
from .config import CollectionConfig
from .cycle import PvPCycle
from .result import CycleResult

CHUNK_EPISODES = 8  # episodes per chunk: part of what a seed means, so a constant
# Cycles that may fail one after another before a run stops: a working set-up fails about one
# cycle in twenty, so twenty in a row means the set-up cannot collect (nothing to grasp in view).
# A chunk stops there too, and the parent, counting across chunks, then stops the run.
MAX_FAILED_IN_A_ROW = 20
# Scenes a worker keeps (the robustness ablation runs three settings at once).
_runners = WorkerCache(size=4)


@dataclass(frozen=True)
class Chunk:
    """One worker job: collect ``episodes`` episodes with ``cfg`` on chunk ``index``'s streams.

    Attributes:
        cfg: The run's settings.
        index: The chunk's number in its run, from 0.
        episodes: Successful cycles wanted.
        origin: (episodes, interventions) in the file when the run started; (0, 0) when new.
        max_failed_in_a_row: Failed cycles in a row after which the chunk stops early.
        first_episode: The file's episode the chunk's first one becomes: where its object
            schedule and rack arrangement start.
    """

    cfg: CollectionConfig
    index: int
    episodes: int
    origin: tuple[int, int] = (0, 0)
    max_failed_in_a_row: int = MAX_FAILED_IN_A_ROW
    first_episode: int = 0


def chunk_spans(episodes: int, have: int, size: int) -> list[tuple[int, int]]:
    """(episodes, first episode) of each chunk of ``size`` that takes ``have`` to ``episodes``."""
    wanted = max(0, episodes - have)
    sizes = [size] * (wanted // size) + ([wanted % size] if wanted % size else [])
    return [(n, have + j * size) for j, n in enumerate(sizes)]


def plan_chunks(
    cfg: CollectionConfig,
    episodes: int,
    origin: tuple[int, int] = (0, 0),
    max_failed_in_a_row: int = MAX_FAILED_IN_A_ROW,
) -> list[Chunk]:
    """The chunks that take a file from ``origin`` to ``episodes`` episodes."""
    spans = chunk_spans(episodes, origin[0], CHUNK_EPISODES)
    return [
        Chunk(cfg, j, n, origin, max_failed_in_a_row, first) for j, (n, first) in enumerate(spans)
    ]


class ChunkRunner:
    """Runs chunks one after another on one bundle, built once (a scene costs seconds)."""

    def __init__(self, cfg: CollectionConfig) -> None:
        self.cfg = cfg
        self.bundle = SimBundle(cfg)
        self.cycle = PvPCycle(self.bundle)

    def cycles(self, chunk: Chunk) -> Iterator[CycleResult]:
        """Yield the chunk's cycles until it holds its episodes or fails too often in a row."""
        tree = SeedTree(chunk.cfg.seed)
        streams = tree.collection(*chunk.origin, chunk=chunk.index)
        self.cycle.restart(streams, first_episode=chunk.first_episode)
        done = streak = 0
        while done < chunk.episodes and streak < chunk.max_failed_in_a_row:
            result = self.cycle.run_cycle()
            success = result.outcome == "success"
            done += success
            streak = 0 if success else streak + 1
            yield result

    def close(self) -> None:
        """Free the bundle's renderers."""
        self.bundle.close()


def run_chunk(chunk: Chunk) -> list[CycleResult]:
    """The executor's job: one chunk on this process's runner for its settings."""
    key = json.dumps(chunk.cfg.to_json_dict(), sort_keys=True)
    runner = _runners.get(key, lambda: ChunkRunner(chunk.cfg))
    return list(runner.cycles(chunk))
