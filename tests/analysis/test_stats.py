"""Cell statistics: seeds' rates averaged, totals summed, failure modes counted per arm; Wilson
intervals, the exact McNemar test, Newcombe's paired interval and the rollouts a gap needs,
checked against hand-computed and published cases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import norm

from analysis.stats import (
    Interval,
    Tally,
    arm_rollouts,
    cells,
    failure_counts,
    mcnemar_exact,
    newcombe_paired,
    object_tallies,
    paired,
    rollouts_for_gap,
    spread,
    success_steps,
    wilson,
)
from tests.analysis.study_records import rollout, rollouts, run_record


def _run(arm, demos, seed, outcomes):
    made = [
        rollout(i, ok, own_target=own, steps=steps, failure=why or None)
        for i, (ok, own, steps, why) in enumerate(outcomes)
    ]
    return run_record(arm, demos, seed, made)


RUNS = [
    _run("pvp", 8, 1, [(True, True, 30, ""), (True, False, 34, ""), (False, False, 9, "dropped")]),
    _run("pvp", 8, 0, [(False, False, 100, "timeout")] * 3),
    _run(
        "kinesthetic",
        8,
        0,
        [(True, True, 44, ""), (False, False, 60, "misplaced")]
        + [(False, False, 100, "gripper never opened")],
    ),
]


def test_cells_average_the_seeds_rates_and_sum_the_rollouts():
    pvp, kin = cells(RUNS)
    assert (pvp.arm, pvp.demos, kin.arm) == ("pvp", 8, "kinesthetic")
    assert pvp.rates == (0.0, pytest.approx(2 / 3))  # ordered by seed
    assert pvp.mean == pytest.approx(1 / 3)
    assert pvp.std == pytest.approx(np.std([0.0, 2 / 3]))
    assert (pvp.successes, pvp.own_target, pvp.rollouts) == (2, 1, 6)
    assert (kin.successes, kin.own_target, kin.rollouts, kin.std) == (1, 1, 3, 0.0)


def test_failure_modes_and_success_lengths_per_arm():
    rollouts = arm_rollouts(RUNS, "pvp")
    counts = failure_counts(rollouts)
    assert counts["timeout"] == 3 and counts["dropped"] == 1 and sum(counts.values()) == 4
    steps = success_steps(rollouts)
    assert (steps.count, steps.mean, steps.std) == (2, 32.0, 2.0)
    assert spread([]) == spread(()) and spread([]).count == 0


def test_wilson_interval_matches_the_hand_computed_score_interval():
    # 7/20: centre (0.35 + z^2/40) / (1 + z^2/20), half-width z / (1 + z^2/20) *
    # sqrt(0.35 * 0.65 / 20 + z^2 / 1600), with z = 1.959964.
    w = wilson(7, 20)
    assert (round(w.low, 4), round(w.high, 4)) == (0.1812, 0.5671)
    assert wilson(0, 10).low == 0.0 and wilson(10, 10).high == 1.0
    assert wilson(0, 0) == Interval(0.0, 1.0)
    # Its ends are the two rates at which the observed rate is z standard errors away.
    z = norm.ppf(0.975)
    for end in (w.low, w.high):
        assert abs(0.35 - end) == pytest.approx(z * np.sqrt(end * (1 - end) / 20))
    with pytest.raises(ValueError):
        wilson(3, 2)


def test_a_cell_carries_the_wilson_interval_of_its_pooled_rollouts():
    pvp, kin = cells(RUNS)
    assert pvp.rate == pytest.approx(2 / 6) and pvp.interval == wilson(2, 6)
    assert kin.interval == wilson(1, 3)


def test_exact_mcnemar_is_the_two_sided_binomial_test_of_the_discordant_pairs():
    # 1 of 10 discordant pairs for A: 2 * (C(10,0) + C(10,1)) / 2^10 = 22 / 1024.
    assert mcnemar_exact(1, 9) == 0.021484375
    assert mcnemar_exact(9, 1) == 0.021484375
    assert mcnemar_exact(0, 0) == 1.0 and mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(0, 5) == 2 / 32


def _wilson_by_root(successes: int, n: int) -> tuple[float, float]:
    """Wilson's ends found as the roots of the score equation, independently of the closed
    form."""
    z, p = norm.ppf(0.975), successes / n

    def score(q: float) -> float:
        return (p - q) ** 2 - z * z * q * (1 - q) / n

    low = 0.0 if successes == 0 else brentq(score, 1e-12, p)
    high = 1.0 if successes == n else brentq(score, p, 1 - 1e-12)
    return low, high


def test_newcombe_paired_interval_on_hand_and_published_cases():
    # Every pair favours A (10 of 10): p1 = 1, p2 = 0, phi = 0 (empty margins), so the lower
    # end is 1 - sqrt(2) z^2 / (10 + z^2) and the upper end is 1.
    z2 = norm.ppf(0.975) ** 2
    only_a = newcombe_paired(0, 10, 0, 0)
    assert only_a.low == pytest.approx(1 - np.sqrt(2) * z2 / (10 + z2)) and only_a.high == 1.0
    # Fagerland, Lydersen and Laake (2014), the complete-response table of Cavo et al.:
    # 59, 6, 16, 80 gives -0.119 to -0.005 by the square-and-add interval.
    cavo = newcombe_paired(59, 6, 16, 80)
    assert (round(cavo.low, 3), round(cavo.high, 3)) == (-0.119, -0.005)


def test_newcombe_paired_interval_matches_the_formula_with_independent_wilson_ends():
    both, a_only, b_only, neither = 10, 5, 1, 14
    n = both + a_only + b_only + neither
    p1, p2 = (both + a_only) / n, (both + b_only) / n
    l1, u1 = _wilson_by_root(both + a_only, n)
    l2, u2 = _wilson_by_root(both + b_only, n)
    cross = both * neither - a_only * b_only - n / 2  # 135 - 15, corrected towards 0
    phi = cross / np.sqrt(15 * 15 * 11 * 19)
    low = p1 - p2 - np.sqrt((p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2)
    high = p1 - p2 + np.sqrt((u1 - p1) ** 2 - 2 * phi * (u1 - p1) * (p2 - l2) + (p2 - l2) ** 2)
    got = newcombe_paired(both, a_only, b_only, neither)
    assert got.low == pytest.approx(low, abs=1e-9) and got.high == pytest.approx(high, abs=1e-9)
    # Positive correlation narrows it against the same margins taken as independent.
    unpaired = p1 - p2 - np.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    assert got.low > unpaired


def test_rollouts_for_a_20_point_gap_by_the_two_proportion_approximation():
    # Around 50 %: (1.96 sqrt(2 * 0.25) + 0.8416 sqrt(0.24 + 0.24))^2 / 0.04 = 96.9 -> 97.
    assert rollouts_for_gap(0.5) == 97
    # Around 10 % (a pooled rate of 3 % is moved up to it): rates 0 and 0.2,
    # (1.96 sqrt(0.18) + 0.8416 sqrt(0.16))^2 / 0.04 = 34.1 -> 35.
    assert rollouts_for_gap(0.03) == rollouts_for_gap(0.1) == 35
    assert rollouts_for_gap(0.97) == 35  # symmetric about a half
    assert rollouts_for_gap(0.5, gap=0.4) < 97 < rollouts_for_gap(0.5, gap=0.1)


def _pairs_run(arm, seed, outcomes):
    return run_record(arm, 16, seed, rollouts(outcomes))


def test_pairs_are_the_same_seed_and_start_of_both_arms_pooled_over_seeds():
    runs = [
        _pairs_run("pvp", 0, [1, 1, 0, 1]),
        _pairs_run("kin", 0, [1, 0, 0, 0]),
        _pairs_run("pvp", 1, [0, 1, 1, 0]),
        _pairs_run("kin", 1, [1, 1, 0, 0]),
        _pairs_run("pvp", 2, [1, 1]),  # its partner has not finished: no pairs from seed 2
    ]
    p = paired(runs, "pvp", "kin", 16)
    # Seed 0: (1,1) (1,0) (0,0) (1,0); seed 1: (0,1) (1,1) (1,0) (0,0).
    assert (p.both, p.a_only, p.b_only, p.neither) == (2, 3, 1, 2)
    assert p.pairs == 8 and p.difference == pytest.approx(2 / 8)
    assert p.p_value == mcnemar_exact(3, 1) and p.interval == newcombe_paired(2, 3, 1, 2)
    assert p.needed == rollouts_for_gap(8 / 16)  # pooled over both arms: 5 + 3 of 16
    assert paired(runs, "kin", "pvp", 16).difference == pytest.approx(-2 / 8)
    assert paired(runs, "pvp", "kin", 32) is None


def test_successes_are_tallied_per_object_started_with():
    made = [
        rollout(0, True, object_name="green_plate"),
        rollout(1, False, object_name="blue_plate"),
        rollout(2, False, object_name="green_plate"),
    ]
    tallies = object_tallies(made)
    assert list(tallies) == ["green_plate", "blue_plate"]
    assert tallies["green_plate"] == Tally(1, 2) and tallies["blue_plate"] == Tally(0, 1)
