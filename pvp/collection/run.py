"""A collection run: cycles until the dataset holds the target number of episodes."""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from pvp.dataset import DatasetMeta, DatasetWriter
from pvp.errors import ConfigError, StalledError
from pvp.executor import Executor, in_order
from pvp.words import counted

from .bundle import SimBundle, collection_scene
from .chunks import MAX_FAILED_IN_A_ROW, ChunkRunner, plan_chunks, run_chunk
from .config import MAX_EPISODES, CollectionConfig
from .result import CycleResult

logger = logging.getLogger(__name__)


@dataclass
class RunStats:
    """Running totals of a collection run (this process only, except ``episodes``).

    Attributes:
        episodes: Episodes in the dataset (including those from before a resume).
        interventions: Interventions counted in the dataset.
        misses: Grasps that lifted nothing and disturbed nothing (retried, no intervention).
        regrasps: TR regrasps made.
        cycles: Cycles run by this process.
        lengths: Lengths of the episodes this process wrote.
        num_candidates: L per cycle.
        num_pruned: K per cycle.
    """

    episodes: int = 0
    interventions: int = 0
    misses: int = 0
    regrasps: int = 0
    cycles: int = 0
    lengths: list[int] | None = None
    num_candidates: list[int] | None = None
    num_pruned: list[int] | None = None

    def __post_init__(self) -> None:
        self.lengths = self.lengths or []
        self.num_candidates = self.num_candidates or []
        self.num_pruned = self.num_pruned or []

    def add(self, result: CycleResult) -> None:
        """Account for one cycle (the dataset counts are set by the caller)."""
        self.cycles += 1
        self.regrasps += result.regrasps
        self.misses += result.outcome == "miss"
        if result.plan is not None:
            self.num_candidates.append(result.plan.num_candidates)
            self.num_pruned.append(result.plan.num_pruned)
        if result.outcome == "success" and result.actions is not None:
            self.lengths.append(len(result.actions))


def check_episodes(episodes: int) -> int:
    """Validate a target episode count (a positive integer)."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or not episodes >= 1:
        raise ConfigError(f"--episodes must be a positive integer, got {episodes!r}")
    if episodes > MAX_EPISODES:
        raise ConfigError(f"--episodes must be at most {MAX_EPISODES}, got {episodes}")
    return episodes


def check_failure_streak(streak: int, result: CycleResult, kept: str, limit: int) -> int:
    """Count a cycle into the streak of failed cycles; stop the run when it reaches ``limit``.

    Args:
        streak: Failed cycles in a row before this one.
        result: This cycle.
        kept: What the run keeps if it stops here (for the message).
        limit: Failed cycles in a row that stop the run.

    Returns:
        The streak after this cycle (0 after a success).

    Raises:
        StalledError: ``limit`` cycles in a row failed.
    """
    streak = 0 if result.outcome == "success" else streak + 1
    if streak >= limit:
        raise StalledError(
            f"stopped after {streak} failed cycles in a row (the last: {result.reason}); {kept}"
        )
    return streak


def dataset_meta(cfg: CollectionConfig) -> DatasetMeta:
    """The dataset metadata of a PvP run: every setting and the seed."""
    return DatasetMeta(
        source="pvp",
        teacher="none",
        task=cfg.task,
        noise_augmented=cfg.noise,
        seed=cfg.seed,
        config=cfg.to_json_dict(),
    )


def collect(
    cfg: CollectionConfig,
    episodes: int,
    out: str | os.PathLike[str],
    resume: bool = False,
    on_cycle: Callable[[CycleResult, RunStats], None] | None = None,
    on_start: Callable[[SimBundle], None] | None = None,
    max_failed_in_a_row: int = MAX_FAILED_IN_A_ROW,
    executor: Executor | None = None,
) -> RunStats:
    """Collect until ``out`` holds ``episodes`` episodes, one durable episode at a time.

    The run is cut into chunks (``pvp.collection.chunks``) written in order, so the file is the
    same whether the chunks run here one after another or on an executor's workers.

    Args:
        cfg: The run's settings (stored in the file; a resume must match them).
        episodes: Target number of episodes in the file.
        out: The HDF5 file.
        resume: Continue an existing file (same settings) to its target count.
        on_cycle: Called after every cycle is written (e.g. a progress bar).
        on_start: Called once with the bundle before the first cycle (e.g. to attach a
            live view to its robot's periodic hooks); only without an executor.
        max_failed_in_a_row: Failed cycles in a row (interventions or misses) that stop the
            run; the episodes written so far stay in ``out``.
        executor: Runs the chunks on workers; None runs them in this process.

    Returns:
        The run's totals.

    Raises:
        StalledError: ``max_failed_in_a_row`` cycles in a row failed.
    """
    check_episodes(episodes)
    if executor is not None and on_start is not None:
        raise ConfigError("a live view watches one scene: collect with one worker")
    meta = dataset_meta(cfg)
    runner = ChunkRunner(cfg) if executor is None else None  # a bad query fails here, first
    if runner is None:
        collection_scene(cfg)
    try:
        # The writer's lock is let go here, not when a traceback that holds it is dropped.
        with DatasetWriter(out, meta, resume=resume) as writer:
            chunks = plan_chunks(
                cfg, episodes, (writer.episodes, writer.interventions), max_failed_in_a_row
            )
            if runner is not None and on_start is not None:
                on_start(runner.bundle)
            if runner is not None:
                results = (r for chunk in chunks for r in runner.cycles(chunk))
            else:
                results = (r for rs in in_order(executor.run(run_chunk, chunks)) for r in rs)
            return _write(results, writer, out, on_cycle, max_failed_in_a_row)
    finally:
        if runner is not None:
            runner.close()


def _write(
    results: Iterable[CycleResult],
    writer: DatasetWriter,
    out: str | os.PathLike[str],
    on_cycle: Callable[[CycleResult, RunStats], None] | None,
    max_failed_in_a_row: int,
) -> RunStats:
    """Write the cycles' episodes and interventions in order, numbering the cycles in the run."""
    stats = RunStats(episodes=writer.episodes, interventions=writer.interventions)
    streak = 0
    for result in results:
        result = dataclasses.replace(result, cycle=stats.cycles + 1)
        if result.outcome == "success":
            writer.add_episode(result.episode(), {"seed": writer.meta.seed})
            stats.episodes = writer.episodes
        elif result.outcome == "intervention":
            stats.interventions = writer.add_intervention()
        stats.add(result)
        if on_cycle is not None:
            on_cycle(result, stats)
        episodes = counted(writer.episodes, "episode")
        kept = f"{out} keeps {episodes}; fix the cause and rerun with --resume"
        streak = check_failure_streak(streak, result, kept, max_failed_in_a_row)
    return stats
