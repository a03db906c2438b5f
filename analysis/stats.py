"""What a study's recorded rollouts and demos add up to.

Every figure here is computed from results.json's records: per-rollout outcomes and demo
lengths. A policy's success rate is its successes over its rollouts; a cell (arm, size)
averages the rates of its seeds, as the paper averages three models. Standard deviations are
population ones (numpy's default, ``ddof=0``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pvp.evaluation.rollout import FAILURES


@dataclass(frozen=True)
class Cell:
    """The policies of one arm at one size.

    Attributes:
        arm: The arm's label.
        demos: Training demos.
        rates: Success rate of each seed's policy, by seed.
        successes: Successful rollouts over all seeds.
        own_target: Of those, the ones back in their object's own slot.
        rollouts: Rollouts over all seeds.
    """

    arm: str
    demos: int
    rates: tuple[float, ...]
    successes: int
    own_target: int
    rollouts: int

    @property
    def mean(self) -> float:
        """Mean success rate over the seeds."""
        return float(np.mean(self.rates))

    @property
    def std(self) -> float:
        """Its population standard deviation."""
        return float(np.std(self.rates))


def _rollouts(run: dict[str, Any]) -> list[dict[str, Any]]:
    return run["rollouts"]


def cells(runs: Sequence[dict[str, Any]]) -> list[Cell]:
    """One cell per (arm, size), in the order the runs are listed."""
    groups: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for run in runs:
        groups.setdefault((run["config"]["arm"], run["config"]["demos"]), []).append(run)
    out = []
    for (arm, demos), members in groups.items():
        members = sorted(members, key=lambda r: r["config"]["seed"])
        rates = tuple(np.mean([r["success"] for r in _rollouts(m)]) for m in members)
        every = [r for m in members for r in _rollouts(m)]
        out.append(
            Cell(
                arm=arm,
                demos=demos,
                rates=tuple(float(x) for x in rates),
                successes=sum(r["success"] for r in every),
                own_target=sum(r["success"] and r["own_target"] for r in every),
                rollouts=len(every),
            )
        )
    return out


@dataclass(frozen=True)
class Spread:
    """Mean and population standard deviation of some values.

    Attributes:
        count: How many values.
        mean: Their mean (0 without values).
        std: Their standard deviation (0 without values).
    """

    count: int
    mean: float
    std: float


def spread(values: Sequence[float]) -> Spread:
    """Count, mean and population standard deviation."""
    a = np.asarray(values, dtype=float)
    if not a.size:
        return Spread(0, 0.0, 0.0)
    return Spread(int(a.size), float(a.mean()), float(a.std()))


def arm_rollouts(runs: Sequence[dict[str, Any]], arm: str) -> list[dict[str, Any]]:
    """Every rollout of every policy of ``arm``."""
    return [r for run in runs if run["config"]["arm"] == arm for r in _rollouts(run)]


def failure_counts(rollouts: Sequence[dict[str, Any]]) -> dict[str, int]:
    """Rollouts per failure mode (every mode listed, zeros included)."""
    return {mode: sum(r["failure"] == mode for r in rollouts) for mode in FAILURES}


def success_steps(rollouts: Sequence[dict[str, Any]]) -> Spread:
    """Policy steps of the successful rollouts."""
    return spread([r["steps"] for r in rollouts if r["success"]])
