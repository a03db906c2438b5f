"""Evaluation starts: drawn by the shared pick-up, the plates in turn, repeatable, paired, and
stored exactly."""

from __future__ import annotations

import numpy as np
import pytest

from pvp.evaluation.evaluate import evaluate, summarize_rollouts
from pvp.evaluation.rollout import RolloutConfig, restore
from pvp.evaluation.starts import load_starts, make_starts, save_starts
from pvp.sim.config import DEFAULT_PLATES, SceneConfig
from pvp.sim.placement import touches_fingers
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene
from pvp.sim.world import SimWorld


class HoldStill:
    """Keeps the hand where it is with the gripper closed."""

    def reset(self, seed: int) -> None:
        self.seed = seed

    def act(self, frame: np.ndarray) -> np.ndarray:
        return np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


PLATES = [p.name for p in DEFAULT_PLATES]


@pytest.fixture(scope="module")
def starts():
    return make_starts("dishrack", 2, seed=4)


def test_rack_starts_take_the_plates_in_turn_from_their_own_slots():
    starts = make_starts("dishrack", len(PLATES) + 1, seed=3)
    # Start i holds plate i mod n, in scene order, whatever the planner would favour.
    assert [s.object_name for s in starts] == [*PLATES, PLATES[0]]
    slots = {p: f"slot_{k}" for p, k in zip(PLATES, SceneConfig().rack.plate_slots, strict=True)}
    assert [s.home for s in starts] == [slots[s.object_name] for s in starts]


def test_starts_hold_their_plate_up_high_and_repeat_under_their_seed(starts):
    assert [s.object_name for s in starts] == PLATES[:2]
    again = make_starts("dishrack", 1, seed=4)
    assert np.array_equal(again[0].state, starts[0].state)
    assert np.array_equal(again[0].target, starts[0].target)
    scene = build_scene()
    robot = SimRobot(scene)
    for s in starts:
        restore(SimWorld(robot), s)
        assert touches_fingers(scene, s.object_name)
        assert scene.object_pose(s.object_name)[2, 3] > 0.3  # lifted far out of the rack
        assert s.home.startswith("slot_") and s.home not in s.taken and len(s.taken) == 3
    assert starts[0].seed != starts[1].seed  # each start seeds the policy's draws anew


def test_starts_round_trip_through_their_file(starts, tmp_path):
    save_starts(tmp_path / "starts.npz", starts)
    back = load_starts(tmp_path / "starts.npz")
    for a, b in zip(starts, back, strict=True):
        assert (a.index, a.seed, a.object_name, a.home, a.taken) == (
            b.index,
            b.seed,
            b.object_name,
            b.home,
            b.taken,
        )
        assert np.array_equal(a.state, b.state) and np.array_equal(a.target, b.target)


def test_evaluate_rolls_out_every_start_and_counts_failures(starts):
    records = evaluate(HoldStill(), "dishrack", starts, RolloutConfig(horizon=3))
    assert [r.index for r in records] == [0, 1]
    summary = summarize_rollouts(records)
    assert summary.rollouts == 2 and summary.successes == 0
    assert summary.failures["gripper never opened"] == 2
    assert all(r.steps == 3 for r in records)
