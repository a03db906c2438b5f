"""The robustness ablation of the paper (Fig. "robustness"): naive, CCG and CCG+TR.

Each variant collects the same number of episodes from the same seed; the failures
(interventions) and the mean number of episodes collected between interventions are compared.
A variant whose cycles fail too often in a row stops there, and its row says so; the others
run on, so one variant that cannot finish does not take the others' results with it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from pvp.errors import StalledError
from pvp.executor import Executor, InOrder

from .chunks import ChunkRunner, plan_chunks, run_chunk
from .config import ABLATIONS, CollectionConfig
from .result import CycleResult
from .run import MAX_FAILED_IN_A_ROW, RunStats, check_episodes, check_failure_streak


@dataclass(frozen=True)
class AblationRow:
    """One variant's result.

    Attributes:
        ablation: ``naive``, ``ccg`` or ``ccg+tr``.
        episodes: Episodes collected.
        failures: Interventions needed.
        misses: Empty grasps retried without an intervention.
        regrasps: TR regrasps.
        cycles: Cycles run.
        length_mean: Mean demo length (steps).
        length_std: Its standard deviation.
        stopped: Why the variant stopped before collecting every episode ("" when it did).
    """

    ablation: str
    episodes: int
    failures: int
    misses: int
    regrasps: int
    cycles: int
    length_mean: float
    length_std: float
    stopped: str = ""

    @property
    def episodes_between_interventions(self) -> float:
        """Mean episodes collected per intervention (all of them when none was needed)."""
        return self.episodes / self.failures if self.failures else float(self.episodes)


class _Tally:
    """One variant's running totals, fed its cycles in order."""

    def __init__(
        self,
        cfg: CollectionConfig,
        on_cycle: Callable[[CycleResult, RunStats], None] | None,
        max_failed_in_a_row: int,
    ) -> None:
        self.cfg, self.on_cycle, self.limit = cfg, on_cycle, max_failed_in_a_row
        self.stats = RunStats()
        self.streak = 0
        self.stopped = ""

    def add(self, result: CycleResult) -> None:
        """Count a cycle; after the variant stopped, its later cycles are not counted."""
        if self.stopped:
            return
        stats = self.stats
        result = dataclasses.replace(result, cycle=stats.cycles + 1)
        stats.episodes += result.outcome == "success"
        stats.interventions += result.outcome == "intervention"
        stats.add(result)
        if self.on_cycle is not None:
            self.on_cycle(result, stats)
        try:
            self.streak = check_failure_streak(self.streak, result, "", self.limit)
        except StalledError as exc:
            self.stopped = str(exc).removesuffix("; ")

    def row(self) -> AblationRow:
        stats = self.stats
        lengths = np.asarray(stats.lengths, dtype=float)
        return AblationRow(
            self.cfg.ablation,
            stats.episodes,
            stats.interventions,
            stats.misses,
            stats.regrasps,
            stats.cycles,
            float(lengths.mean()) if lengths.size else 0.0,
            float(lengths.std()) if lengths.size else 0.0,
            self.stopped,
        )


def run_variant(
    cfg: CollectionConfig,
    episodes: int,
    on_cycle: Callable[[CycleResult, RunStats], None] | None = None,
    max_failed_in_a_row: int = MAX_FAILED_IN_A_ROW,
) -> AblationRow:
    """Collect ``episodes`` episodes in memory, in this process (nothing written), and count
    the failures; the cycles are those of a collection run with the same settings.

    A variant whose cycles fail ``max_failed_in_a_row`` times in a row stops there; its row
    says why (:attr:`AblationRow.stopped`).
    """
    check_episodes(episodes)
    tally = _Tally(cfg, on_cycle, max_failed_in_a_row)
    runner = ChunkRunner(cfg)
    try:
        for chunk in plan_chunks(cfg, episodes, max_failed_in_a_row=max_failed_in_a_row):
            for result in runner.cycles(chunk):
                tally.add(result)
            if tally.stopped:
                break
    finally:
        runner.close()
    return tally.row()


def run_robustness(
    cfg: CollectionConfig,
    episodes: int,
    on_cycle: Callable[[str, CycleResult, RunStats], None] | None = None,
    executor: Executor | None = None,
    ablations: Sequence[str] = ABLATIONS,
) -> list[AblationRow]:
    """Run each of ``ablations`` with otherwise identical settings: one after another in this
    process, or all their chunks at once on ``executor``'s workers (the same rows). A
    variant's cycles depend on its own settings alone, so its row is the same whichever
    others run beside it."""
    check_episodes(episodes)
    variants = [dataclasses.replace(cfg, ablation=ablation) for ablation in ablations]

    def hook(name: str) -> Callable[[CycleResult, RunStats], None] | None:
        return None if on_cycle is None else (lambda r, s: on_cycle(name, r, s))

    if executor is None:
        return _unless_all_stopped([run_variant(v, episodes, hook(v.ablation)) for v in variants])
    tallies = [_Tally(v, hook(v.ablation), MAX_FAILED_IN_A_ROW) for v in variants]
    orders = [InOrder() for _ in variants]
    jobs = [(i, chunk) for i, v in enumerate(variants) for chunk in plan_chunks(v, episodes)]
    for index, results in executor.run(run_chunk, [chunk for _, chunk in jobs]):
        variant, chunk = jobs[index]
        for due in orders[variant].push(chunk.index, results):
            for result in due:
                tallies[variant].add(result)
    return _unless_all_stopped([tally.row() for tally in tallies])


def _unless_all_stopped(rows: list[AblationRow]) -> list[AblationRow]:
    """The rows, or a :class:`StalledError` when no variant could finish (nothing to compare)."""
    if rows and all(r.stopped for r in rows):
        first = rows[0]
        raise StalledError(
            f"every variant stopped, the {first.ablation} variant {first.stopped}; nothing was "
            "written"
        )
    return rows


def format_table(rows: list[AblationRow]) -> str:
    """A Markdown table of the rows."""
    lines = [
        "| ablation | episodes | failures | episodes between interventions | misses | "
        "regrasps | demo length |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.ablation} | {r.episodes} | {r.failures} | "
            f"{r.episodes_between_interventions:.1f} | {r.misses} | {r.regrasps} | "
            f"{_length_words(r)} |"
        )
    lines += [f"\nThe {r.ablation} variant {r.stopped}." for r in rows if r.stopped]
    return "\n".join(lines)


def _length_words(row: AblationRow) -> str:
    """Mean +- std of the demos' length, or a dash where the variant kept none."""
    return f"{row.length_mean:.2f} +- {row.length_std:.2f}" if row.episodes else "-"


def format_failures(failures: list[tuple[str, CycleResult]]) -> str:
    """A Markdown list of every intervention: ablation, cycle, object and why."""
    if not failures:
        return "No intervention was needed."
    lines = ["| ablation | cycle | object | why |", "|---|---|---|---|"]
    for ablation, result in failures:
        why = result.reason.replace("|", "/")
        lines.append(f"| {ablation} | {result.cycle} | {result.object_name} | {why} |")
    return "\n".join(lines)
