"""The report's statistics: the verdict sentence per size, the paired table, the intervals, and
the starts and successes per plate, all from results records made here."""

from __future__ import annotations

import math

import pytest

from analysis import stats
from analysis.report import comparisons, paired_comparisons, report_markdown, verdict
from analysis.results import StudyResults
from analysis.settings import compare_settings, noise_settings, sizes_settings
from analysis.stats import Interval, Paired
from analysis.timing import StudySeconds, StudyTiming
from tests.analysis.study_records import rollouts, run_record, study_results

TIMING = StudyTiming("a local process pool", 1, 0, 0, StudySeconds(*[1.0] * 7))


def _paired(a_only: int, b_only: int, both: int = 5, neither: int = 5) -> Paired:
    return Paired(
        arm_a="pvp",
        arm_b="kinesthetic",
        demos=32,
        both=both,
        a_only=a_only,
        b_only=b_only,
        neither=neither,
        p_value=stats.mcnemar_exact(a_only, b_only),
        interval=stats.newcombe_paired(both, a_only, b_only, neither),
        needed=97,
        detectable=stats.detectable_gap(
            (2 * both + a_only + b_only) / (2 * (both + a_only + b_only + neither)),
            both + a_only + b_only + neither,
        ),
    )


def test_a_separated_size_says_who_is_ahead_by_how_much_and_how_sure():
    p = _paired(a_only=9, b_only=1)  # 20 pairs, pvp 14 of 20, kinesthetic 6 of 20
    lo, hi = 100 * p.interval.low, 100 * p.interval.high
    assert verdict(p, seeds=2) == (
        "32 demos, pvp against kinesthetic: pvp ahead of kinesthetic by 40.0 points "
        f"(95 % interval {lo:.1f} to {hi:.1f}, McNemar p = 0.0215)."
    )
    # The other way round the interval is turned to the leader's side.
    flipped = _paired(a_only=1, b_only=9)
    assert verdict(flipped, seeds=2) == (
        "32 demos, pvp against kinesthetic: kinesthetic ahead of pvp by 40.0 points "
        f"(95 % interval {-100 * flipped.interval.high:.1f} to "
        f"{-100 * flipped.interval.low:.1f}, McNemar p = 0.0215)."
    )
    assert 0 < -flipped.interval.high < -flipped.interval.low


def test_an_unseparated_size_says_what_the_study_would_need():
    p = _paired(a_only=3, b_only=2, neither=10)  # 20 pairs; p = 1: 3 of 5 discordant for pvp
    assert verdict(p, seeds=3) == (
        "32 demos, pvp against kinesthetic: not separated at this scale (difference 5.0 "
        f"points, 95 % interval {100 * p.interval.low:.1f} to {100 * p.interval.high:.1f}, "
        "McNemar p = 1); about 97 rollouts per cell (33 per policy over 3 seeds) would detect "
        "a 20-point gap with 80 % power."
    )
    # Separation is the test's call at 0.05, not the size of the difference.
    assert "not separated" in verdict(_paired(a_only=7, b_only=1), seeds=3)  # p = 0.0703
    assert "ahead" in verdict(_paired(a_only=8, b_only=0), seeds=3)  # p = 0.0078


# At 8 demos pvp places 8 of 8 starts of both seeds and kinesthetic 1 of 8 (14 discordant pairs
# for pvp, none against); at 16 demos they agree but on one start of seed 0.
OUTCOMES = {
    ("pvp", 8): [[1] * 8, [1] * 8],
    ("kinesthetic", 8): [[1, 0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0, 0, 1]],
    ("pvp", 16): [[1, 1, 0, 0, 1, 0, 1, 0], [0, 1, 0, 1, 0, 1, 0, 1]],
    ("kinesthetic", 16): [[1, 1, 0, 0, 1, 0, 0, 0], [0, 1, 0, 1, 0, 1, 0, 1]],
}


def _results() -> StudyResults:
    runs = [
        run_record(arm, demos, seed, rollouts(outcomes))
        for (arm, demos), per_seed in OUTCOMES.items()
        for seed, outcomes in enumerate(per_seed)
    ]
    return study_results(compare_settings(sizes=(8, 16), seeds=2, rollouts=8, preset="ci"), runs)


def test_the_report_gives_each_size_its_verdict_and_paired_row():
    results = _results()
    report = report_markdown(results, TIMING)
    at_8, at_16 = paired_comparisons(results)
    assert (at_8.both, at_8.a_only, at_8.b_only, at_8.neither) == (2, 14, 0, 0)
    assert at_8.p_value == 2 / 2**14
    assert (at_16.a_only, at_16.b_only, at_16.pairs) == (1, 0, 16)
    assert f"- {verdict(at_8, 2)}" in report and "pvp ahead of kinesthetic by 87.5 points" in report
    assert f"- {verdict(at_16, 2)}" in report and "not separated at this scale" in report
    row = f"| 8 | pvp | kinesthetic | 16 | 2 | 14 | 0 | 0 | 87.5 | {_span(at_8.interval)} |"
    assert row in report
    assert "Newcombe's square-and-add interval" in report and "exact McNemar test" in report


def _span(interval: Interval) -> str:
    return f"{100 * interval.low:.1f} to {100 * interval.high:.1f}"


def test_cells_carry_their_wilson_interval_and_the_starts_and_plates_are_counted():
    report = report_markdown(_results(), TIMING)
    # pvp at 8 demos: 16 of 16; kinesthetic at 8: 2 of 16.
    assert f"| 16/16 | 16/16 | 100.00 | {_span(stats.wilson(16, 16))} |" in report
    assert f"| 2/16 | 2/16 | 12.50 | {_span(stats.wilson(2, 16))} |" in report
    assert (
        "8 starts (seed 0): green_plate from slot_0 2, blue_plate from slot_3 2, red_plate "
        "from slot_6 2, wheat_straw_plate from slot_9 2." in report
    )
    # Per plate over both sizes and seeds (start i holds plate i mod 4): at 16 demos pvp placed
    # green at starts 0 and 4 of seed 0 only, kinesthetic never placed red.
    assert "| policy | green_plate | blue_plate | red_plate | wheat_straw_plate |" in report
    assert "| pvp | 6/8 | 7/8 | 5/8 | 6/8 |" in report
    assert "| kinesthetic | 3/8 | 3/8 | 0/8 | 3/8 |" in report


def test_the_noise_study_pairs_with_and_without_noise_for_each_head():
    results = study_results(noise_settings(demos=8, seeds=2, rollouts=8, preset="ci"), [])
    assert [d.noise_augmented for d in results.datasets] == [False, True]
    pairs = [("gaussian noise", "gaussian plain"), ("gmm noise", "gmm plain")]
    assert comparisons(results) == pairs
    one = sizes_settings("data/pvp.hdf5", "pvp", "dishrack", True, (8, 16), 2, 8, preset="ci")
    assert comparisons(study_results(one, [])) == []


@pytest.mark.parametrize("needed, seeds", [(97, 3), (35, 1), (100, 7)])
def test_the_power_statement_splits_the_cell_over_its_seeds(needed, seeds):
    p = Paired("a", "b", 4, 1, 1, 1, 1, 1.0, Interval(-0.5, 0.5), needed)
    assert f"about {needed} rollouts per cell ({math.ceil(needed / seeds)} per policy" in verdict(
        p, seeds
    )


def test_an_unseparated_study_already_large_enough_says_the_gap_it_would_detect():
    from analysis.stats import detectable_gap, rollouts_for_gap

    assert rollouts_for_gap(0.5) == 97 and detectable_gap(0.5, 97) == 0.20
    assert detectable_gap(0.5, 96) == 0.21 and detectable_gap(0.5, 1) == 1.0
    p = _paired(both=60, a_only=20, b_only=10, neither=60)  # 150 pairs, p = 0.099
    assert p.pairs == 150 and p.needed <= 150
    assert verdict(p, seeds=3) == (
        "32 demos, pvp against kinesthetic: not separated (difference 6.7 points, 95 % "
        f"interval {100 * p.interval.low:.1f} to {100 * p.interval.high:.1f}, McNemar p = "
        f"{p.p_value:.3g}); its 150 rollouts per cell would detect a gap of "
        f"{100 * p.detectable:.0f} points with 80 % power."
    )
    assert p.detectable < 0.20
