"""The robustness ablation of the paper (Fig. "robustness"): naive, CCG and CCG+TR.

Each variant collects the same number of episodes from the same seed; the failures
(interventions) and the mean number of episodes collected between interventions are compared.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .config import ABLATIONS, CollectionConfig
from .cycle import Collector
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
    """

    ablation: str
    episodes: int
    failures: int
    misses: int
    regrasps: int
    cycles: int
    length_mean: float
    length_std: float

    @property
    def episodes_between_interventions(self) -> float:
        """Mean episodes collected per intervention (all of them when none was needed)."""
        return self.episodes / self.failures if self.failures else float(self.episodes)


def run_variant(
    cfg: CollectionConfig,
    episodes: int,
    on_cycle: Callable[[CycleResult, RunStats], None] | None = None,
    max_failed_in_a_row: int = MAX_FAILED_IN_A_ROW,
) -> AblationRow:
    """Collect ``episodes`` episodes in memory (nothing written) and count the failures.

    Raises:
        StalledError: ``max_failed_in_a_row`` cycles in a row failed.
    """
    check_episodes(episodes)
    stats = RunStats()
    streak = 0
    kept = f"the {cfg.ablation} variant cannot collect; nothing was written"
    with Collector(cfg) as collector:  # the streams of a new collection run with cfg.seed
        while stats.episodes < episodes:
            result = collector.run_cycle()
            stats.episodes += result.outcome == "success"
            stats.interventions += result.outcome == "intervention"
            stats.add(result)
            if on_cycle is not None:
                on_cycle(result, stats)
            streak = check_failure_streak(streak, result, kept, max_failed_in_a_row)
    lengths = np.asarray(stats.lengths, dtype=float)
    return AblationRow(
        cfg.ablation,
        stats.episodes,
        stats.interventions,
        stats.misses,
        stats.regrasps,
        stats.cycles,
        float(lengths.mean()) if lengths.size else 0.0,
        float(lengths.std()) if lengths.size else 0.0,
    )


def run_robustness(
    cfg: CollectionConfig,
    episodes: int,
    on_cycle: Callable[[str, CycleResult, RunStats], None] | None = None,
) -> list[AblationRow]:
    """Run every ablation with otherwise identical settings."""
    rows = []
    for ablation in ABLATIONS:
        variant = dataclasses.replace(cfg, ablation=ablation)

        def hook(result, stats, name=ablation):
            if on_cycle is not None:
                on_cycle(name, result, stats)

        rows.append(run_variant(variant, episodes, hook))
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
            f"{r.length_mean:.2f} +- {r.length_std:.2f} |"
        )
    return "\n".join(lines)


def format_failures(failures: list[tuple[str, CycleResult]]) -> str:
    """A Markdown list of every intervention: ablation, cycle, object and why."""
    if not failures:
        return "No intervention was needed."
    lines = ["| ablation | cycle | object | why |", "|---|---|---|---|"]
    for ablation, result in failures:
        why = result.reason.replace("|", "/")
        lines.append(f"| {ablation} | {result.cycle} | {result.object_name} | {why} |")
    return "\n".join(lines)
