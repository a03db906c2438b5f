"""Cell statistics: seeds' rates averaged, totals summed, failure modes counted per arm."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.stats import arm_rollouts, cells, failure_counts, spread, success_steps


def _run(arm, demos, seed, outcomes):
    rollouts = [
        {"success": ok, "own_target": own, "steps": steps, "failure": "" if ok else why}
        for ok, own, steps, why in outcomes
    ]
    return {"config": {"arm": arm, "demos": demos, "seed": seed}, "rollouts": rollouts}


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
