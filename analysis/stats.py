"""What a study's recorded rollouts and demos add up to.

Every figure here is computed from results.json's records (:mod:`analysis.results`):
per-rollout outcomes and demo lengths. A policy's success rate is its successes over its
rollouts; a cell (arm, size) averages the rates of its seeds, as the paper averages three
models, and pools its rollouts over the seeds for a Wilson 95 % score interval. Standard
deviations are population ones (numpy's default, ``ddof=0``).

Two arms at one size are compared on the same starts (:func:`paired`): every policy of a study
faces the same list, so rollout ``i`` of arm A's seed ``s`` and rollout ``i`` of arm B's seed
``s`` make a pair. The pairs of every seed are pooled for an exact McNemar test and Newcombe's
interval of the paired difference (:func:`newcombe_paired`); :func:`rollouts_for_gap` says how
many rollouts per cell a gap of a given size needs. Pooling takes the pairs as independent,
though each start recurs once per seed: where a start alone decides the outcome, the test
and the interval are somewhat too confident.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import stats as sps

from pvp.outcomes import FailureMode

if TYPE_CHECKING:
    from pvp.evaluation.rollout import RolloutRecord

    from .runs import RunRecord

CONFIDENCE = 0.95  # every interval of the report


@dataclass(frozen=True)
class Interval:
    """A confidence interval of a rate or of a difference of rates (fractions, not percent).

    Attributes:
        low: Its lower end.
        high: Its upper end.
    """

    low: float
    high: float


def _z(confidence: float) -> float:
    """The standard normal quantile that leaves ``(1 - confidence) / 2`` in each tail."""
    return float(sps.norm.ppf(0.5 + confidence / 2))


def wilson(successes: int, trials: int, confidence: float = CONFIDENCE) -> Interval:
    """Wilson's score interval of a binomial rate.

    The ends are the two rates ``p`` at which the observed rate lies ``z`` standard errors
    ``sqrt(p (1 - p) / n)`` from ``p``; unlike the normal approximation around the observed
    rate it stays inside [0, 1] and keeps its coverage at 0 or n successes.

    Args:
        successes: Successful trials.
        trials: All trials (0 gives the uninformative [0, 1]).
        confidence: Coverage of the interval.

    Raises:
        ValueError: ``successes`` is outside [0, trials].
    """
    if not 0 <= successes <= trials:
        raise ValueError(f"{successes} successes in {trials} trials")
    if trials == 0:
        return Interval(0.0, 1.0)
    z, n, p = _z(confidence), trials, successes / trials
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # At 0 or n successes one end is exactly 0 or 1; the formula leaves a rounding error.
    low = 0.0 if successes == 0 else centre - half
    high = 1.0 if successes == trials else centre + half
    return Interval(low, high)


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

    @property
    def rate(self) -> float:
        """Success rate over every rollout of every seed (0 without rollouts)."""
        return self.successes / self.rollouts if self.rollouts else 0.0

    @property
    def interval(self) -> Interval:
        """Wilson 95 % score interval of :attr:`rate`."""
        return wilson(self.successes, self.rollouts)


def cells(runs: Sequence[RunRecord]) -> list[Cell]:
    """One cell per (arm, size), in the order the runs are listed."""
    groups: dict[tuple[str, int], list[RunRecord]] = {}
    for run in runs:
        groups.setdefault((run.config.arm, run.config.demos), []).append(run)
    out = []
    for (arm, demos), members in groups.items():
        members = sorted(members, key=lambda r: r.config.seed)
        rates = tuple(np.mean([r.success for r in m.rollouts]) for m in members)
        every = [r for m in members for r in m.rollouts]
        out.append(
            Cell(
                arm=arm,
                demos=demos,
                rates=tuple(float(x) for x in rates),
                successes=sum(r.success for r in every),
                own_target=sum(r.success and r.own_target for r in every),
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


def arm_rollouts(runs: Sequence[RunRecord], arm: str) -> list[RolloutRecord]:
    """Every rollout of every policy of ``arm``."""
    return [r for run in runs if run.config.arm == arm for r in run.rollouts]


def failure_counts(rollouts: Sequence[RolloutRecord]) -> dict[FailureMode, int]:
    """Rollouts per failure mode (every mode listed, in order, zeros included)."""
    return {mode: sum(r.failure is mode for r in rollouts) for mode in FailureMode}


def success_steps(rollouts: Sequence[RolloutRecord]) -> Spread:
    """Policy steps of the successful rollouts."""
    return spread([r.steps for r in rollouts if r.success])


@dataclass(frozen=True)
class Tally:
    """Successes out of rollouts.

    Attributes:
        successes: Successful rollouts.
        rollouts: All rollouts.
    """

    successes: int
    rollouts: int


def object_tallies(rollouts: Sequence[RolloutRecord]) -> dict[str, Tally]:
    """Successes per object the rollouts started with, in the order objects first appear."""
    out: dict[str, Tally] = {}
    for r in rollouts:
        t = out.get(r.object_name, Tally(0, 0))
        out[r.object_name] = Tally(t.successes + bool(r.success), t.rollouts + 1)
    return out


def mcnemar_exact(a_only: int, b_only: int) -> float:
    """Exact McNemar test: the two-sided binomial test of the discordant pairs.

    Under the null hypothesis (both arms succeed equally often) a discordant pair is as likely
    to favour either arm, so the pairs that favour A are Binomial(a_only + b_only, 1/2).

    Args:
        a_only: Pairs where only arm A succeeded.
        b_only: Pairs where only arm B succeeded.

    Returns:
        The p-value (1 without discordant pairs).
    """
    n = a_only + b_only
    if n == 0:
        return 1.0
    return float(sps.binomtest(a_only, n, 0.5, alternative="two-sided").pvalue)


def newcombe_paired(
    both: int, a_only: int, b_only: int, neither: int, confidence: float = CONFIDENCE
) -> Interval:
    """Newcombe's interval of the difference of two paired rates, A's minus B's.

    Newcombe (1998, Statistics in Medicine 17:2635, method 10), the square-and-add interval:
    the Wilson intervals of both rates are combined as for independent rates, less the
    covariance the pairs imply through the phi coefficient of the 2x2 table. As Newcombe
    gives it, phi's numerator ``both * neither - a_only * b_only`` is reduced by ``n / 2``
    when positive (0 if that makes it negative), and phi is 0 where a margin is empty.

    Args:
        both: Pairs where both arms succeeded.
        a_only: Pairs where only A succeeded.
        b_only: Pairs where only B succeeded.
        neither: Pairs where neither did.
        confidence: Coverage of the interval.

    Raises:
        ValueError: No pairs, or a negative count.
    """
    counts = (both, a_only, b_only, neither)
    n = sum(counts)
    if n == 0 or min(counts) < 0:
        raise ValueError(f"no paired difference from the table {counts}")
    p1, p2 = (both + a_only) / n, (both + b_only) / n
    w1 = wilson(both + a_only, n, confidence)
    w2 = wilson(both + b_only, n, confidence)
    margins = (both + a_only) * (b_only + neither) * (both + b_only) * (a_only + neither)
    cross = both * neither - a_only * b_only
    if cross > 0:  # the continuity correction of the correlation, only towards 0
        cross = max(0.0, cross - n / 2)
    phi = cross / math.sqrt(margins) if margins else 0.0
    d1, u1 = p1 - w1.low, w1.high - p1
    d2, u2 = p2 - w2.low, w2.high - p2
    below = math.sqrt(max(0.0, d1 * d1 - 2 * phi * d1 * u2 + u2 * u2))
    above = math.sqrt(max(0.0, u1 * u1 - 2 * phi * u1 * d2 + d2 * d2))
    diff = p1 - p2
    return Interval(max(-1.0, diff - below), min(1.0, diff + above))


def rollouts_for_gap(rate: float, gap: float = 0.2, power: float = 0.8, alpha: float = 0.05) -> int:
    """Rollouts per cell that detect a gap of ``gap`` between two arms with ``power``.

    The two-proportion normal approximation (Fleiss, without continuity correction) for two
    rates ``gap`` apart centred on ``rate`` (the pooled rate of both arms, moved inward so that
    both rates lie in [0, 1]), at two-sided level ``alpha``:
    ``n = (z_a sqrt(2 p q) + z_b sqrt(p1 q1 + p2 q2))^2 / gap^2``. It treats the arms as
    independent samples; pairing on the same starts needs no more than this when the two arms'
    outcomes on a start are positively correlated, so it is the conservative figure.

    Args:
        rate: The success rate both arms are centred on.
        gap: The difference to detect (a fraction: 0.2 is 20 points).
        power: Chance of detecting it.
        alpha: Two-sided significance level.

    Raises:
        ValueError: ``gap`` is not in (0, 1].
    """
    if not 0 < gap <= 1:
        raise ValueError(f"a gap must be in (0, 1], got {gap}")
    centre = min(max(rate, gap / 2), 1 - gap / 2)
    p1, p2 = centre - gap / 2, centre + gap / 2
    z_a, z_b = _z(1 - alpha), float(sps.norm.ppf(power))
    spread_null = z_a * math.sqrt(2 * centre * (1 - centre))
    spread_alt = z_b * math.sqrt(p1 * (1 - p1) + p2 * (1 - p2))
    # Rounded first: floating error must not turn an exact 97.0 into 98.
    return math.ceil(round(((spread_null + spread_alt) / gap) ** 2, 9))


def detectable_gap(rate: float, rollouts: int, power: float = 0.8, alpha: float = 0.05) -> float:
    """The smallest gap, in whole points, that ``rollouts`` per cell detect with ``power``
    around ``rate`` (:func:`rollouts_for_gap` inverted); 1.0 if not even a 100-point one."""
    for points in range(1, 101):
        if rollouts_for_gap(rate, points / 100, power, alpha) <= rollouts:
            return points / 100
    return 1.0


@dataclass(frozen=True)
class Paired:
    """Two arms at one size on the same starts: the pairs (seed, start) pooled over seeds.

    Attributes:
        arm_a: The first arm (differences are A's rate minus B's).
        arm_b: The second arm.
        demos: Training demos.
        both: Pairs where both arms succeeded.
        a_only: Pairs where only A succeeded.
        b_only: Pairs where only B succeeded.
        neither: Pairs where neither did.
        p_value: Exact McNemar test of the discordant pairs (:func:`mcnemar_exact`).
        interval: 95 % interval of the difference (:func:`newcombe_paired`).
        needed: Rollouts per cell that detect a 20-point gap with 80 % power at alpha 0.05,
            around the pooled rate (:func:`rollouts_for_gap`).
        detectable: The smallest gap the pairs detect with 80 % power around the pooled rate
            (:func:`detectable_gap`).
    """

    arm_a: str
    arm_b: str
    demos: int
    both: int
    a_only: int
    b_only: int
    neither: int
    p_value: float
    interval: Interval
    needed: int
    detectable: float = 1.0

    @property
    def pairs(self) -> int:
        """All pairs."""
        return self.both + self.a_only + self.b_only + self.neither

    @property
    def difference(self) -> float:
        """A's success rate minus B's over the pairs."""
        return (self.a_only - self.b_only) / self.pairs


def _outcomes(runs: Sequence[RunRecord], arm: str, demos: int) -> dict[tuple[int, int], bool]:
    """(seed, start index) -> success, for every rollout of ``arm`` at ``demos``."""
    return {
        (run.config.seed, r.index): bool(r.success)
        for run in runs
        if run.config.arm == arm and run.config.demos == demos
        for r in run.rollouts
    }


def paired(runs: Sequence[RunRecord], arm_a: str, arm_b: str, demos: int) -> Paired | None:
    """The paired comparison of ``arm_a`` and ``arm_b`` at ``demos``; None without pairs.

    A pair is the rollout of both arms' policies of one training seed from one start; a
    rollout whose partner is missing (a run not finished yet) is left out.
    """
    a, b = _outcomes(runs, arm_a, demos), _outcomes(runs, arm_b, demos)
    keys = sorted(a.keys() & b.keys())
    if not keys:
        return None
    table = {(x, y): sum(a[k] == x and b[k] == y for k in keys) for x in (1, 0) for y in (1, 0)}
    both, a_only, b_only, neither = table[1, 1], table[1, 0], table[0, 1], table[0, 0]
    pooled = (2 * both + a_only + b_only) / (2 * len(keys))
    return Paired(
        arm_a=arm_a,
        arm_b=arm_b,
        demos=demos,
        both=both,
        a_only=a_only,
        b_only=b_only,
        neither=neither,
        p_value=mcnemar_exact(a_only, b_only),
        interval=newcombe_paired(both, a_only, b_only, neither),
        needed=rollouts_for_gap(pooled),
        detectable=detectable_gap(pooled, len(keys)),
    )
