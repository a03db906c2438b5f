"""Corrections: the simulated corrector's rules, the takeover, and the episode it leaves."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pvp.dataset import DatasetWriter, open_dataset
from pvp.errors import ConfigError
from pvp.evaluation.starts import StartSource
from pvp.placement import PLATE_MAX_TILT_DEG
from pvp.reversal import ACTION_DIM
from pvp.seeding import SeedTree
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene
from pvp.sim.world import SimWorld
from teleop.correct_run import CorrectionSettings, collect_corrections
from teleop.correction import SimulatedCorrector, TakeoverRules, correct_rollout
from teleop.simulated_teacher import SimulatedTeacher


class ConstantPolicy:
    """A test double: the same action at every step."""

    def __init__(self, action) -> None:
        self.action = np.asarray(action, dtype=float)
        self.steps = 0

    def reset(self, seed: int) -> None:
        self.steps = 0

    def act(self, frame: np.ndarray) -> np.ndarray:
        self.steps += 1
        return self.action


HOVER = [0, 0, 0, 0, 0, 0, 1.0]  # stay put, gripper closed
LET_GO = [0, 0, 0, 0, 0, 0, 0.0]  # stay put, gripper open
TILT = [0, 0, 0, np.radians(8.0), 0, 0, 1.0]  # roll the plate 8 degrees a step


@pytest.fixture(scope="module")
def start():
    with StartSource("dishrack", seed=2, branch="correction") as source:
        return source.draw(0)


@pytest.fixture(scope="module")
def world(start):
    with SimWorld(SimRobot(build_scene(start.scene))) as w:
        yield w


def _corrected(world, start, action, rules=None):
    teacher = SimulatedTeacher(SeedTree(2).starts("correction").corrector(0))
    policy = ConstantPolicy(action)
    outcome = correct_rollout(world, policy, start, SimulatedCorrector(rules), teacher)
    return outcome, policy


def test_correction_starts_come_from_their_own_branch_never_the_evaluations(start):
    with StartSource("dishrack", seed=2) as source:
        evaluation = source.draw(0)
    assert start.seed != evaluation.seed
    assert not np.array_equal(start.state, evaluation.state)
    assert start.goal is not None and start.goal.shape == (4, 4)


def test_a_policy_that_goes_nowhere_is_taken_over_after_the_stall_and_marked(world, start):
    rules = TakeoverRules(stall_steps=6)
    outcome, _ = _corrected(world, start, HOVER, rules)
    assert outcome.trigger == "no progress" and outcome.takeover_step == 6
    episode = outcome.episode
    expert = episode.obs["expert"][:, 0]
    assert expert.dtype == bool and expert.shape == (episode.num_samples,)
    assert not expert[:6].any() and expert[6:].all()
    np.testing.assert_array_equal(episode.actions[:6], np.tile(HOVER, (6, 1)))
    assert episode.attrs["takeover_step"] == 6 and episode.attrs["trigger"] == "no progress"
    # The corrector's last action opens the hand: the demos' release.
    assert episode.actions[-1, 6] == 0.0 and episode.actions.shape[1] == ACTION_DIM
    assert outcome.placed == bool(outcome.target) == episode.attrs["placed"]


def test_an_opening_away_from_a_free_slot_is_stopped_before_it_happens(world, start):
    outcome, policy = _corrected(world, start, LET_GO)
    assert outcome.trigger == "release out of place" and outcome.takeover_step == 0
    assert policy.steps == 1  # the proposed opening was never executed
    assert outcome.episode.obs["expert"].all()


def test_a_plate_tilted_past_the_placement_limit_is_taken_over(world, start):
    outcome, _ = _corrected(world, start, TILT)
    assert outcome.trigger == "tilted"
    # Each executed step rolls the target by 8 degrees: the rule fires at the first frame
    # past the limit, a few steps in, never before the plate could have got there.
    assert PLATE_MAX_TILT_DEG / 8.0 - 4 < outcome.takeover_step < PLATE_MAX_TILT_DEG / 8.0 + 4


def test_rules_out_of_range_are_refused():
    for bad in ({"stall_steps": 0}, {"progress_m": 0.0}, {"max_tilt_deg": 120.0}):
        with pytest.raises(ConfigError):
            TakeoverRules(**bad)


def test_a_correction_run_writes_one_episode_per_rollout_and_resumes_where_it_stopped(tmp_path):
    settings = CorrectionSettings(rollouts=2, seed=3, rules=TakeoverRules(stall_steps=4))
    policy = ConstantPolicy(HOVER)
    path = tmp_path / "corrections.hdf5"
    with DatasetWriter(path, settings.meta()) as writer:
        first = collect_corrections(policy, writer, dataclasses.replace(settings, rollouts=1))
    with DatasetWriter(path, settings.meta(), resume=True) as writer:
        rest = collect_corrections(policy, writer, settings)
    assert [o.index for o in first + rest] == [0, 1]
    data = open_dataset(path)
    assert data.meta.source == "correction" and data.num_episodes == 2
    for i, outcome in enumerate(first + rest):
        episode = data.episode(i)
        assert episode.attrs["takeover_step"] == outcome.takeover_step == 4
        assert episode.obs["expert"].shape == (episode.num_samples, 1)
        assert episode.num_samples == outcome.steps
