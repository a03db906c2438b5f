"""The placing task as a Gymnasium environment: the checker's contract, and eval's judge."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pvp.envs  # noqa: F401  (registers the environments)
from pvp.evaluation.evaluate import evaluate
from pvp.evaluation.rollout import RolloutConfig
from pvp.evaluation.starts import make_starts
from pvp.policy.runner import LearnedPolicy
from tests.policy.conftest import train_ci_run

SHORT = RolloutConfig(horizon=12)


def test_both_tasks_are_registered_under_the_pvp_namespace():
    for env_id, task in pvp.envs.ENV_IDS.items():
        spec = gymnasium.spec(env_id)
        assert spec.kwargs["task"] == task and spec.max_episode_steps is None


def test_the_placing_environment_passes_gymnasiums_checker():
    env = gymnasium.make("pvp/PlaceDish-v0", rollout=RolloutConfig(horizon=4))
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


@pytest.fixture(scope="module")
def ci_policy(tmp_path_factory) -> LearnedPolicy:
    folder = tmp_path_factory.mktemp("env")
    policy, _ = LearnedPolicy.load(train_ci_run(folder))
    return policy


def _episode(env, policy, obs, info):
    policy.reset(info["policy_seed"])
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs["wrist"][-1]))
        total += reward
        assert obs["wrist"].shape == (4, 128, 128, 3) and obs["tcp_pose"].shape == (7,)
        if terminated or truncated:
            return info["rollout"], total, terminated, truncated


def test_seeded_resets_meet_evals_starts_in_order_and_its_outcomes(ci_policy):
    starts = make_starts("dishrack", 2, seed=5)
    expected = evaluate(ci_policy, "dishrack", starts, SHORT)
    env = gymnasium.make("pvp/PlaceDish-v0", rollout=SHORT)
    try:
        records = []
        obs, info = env.reset(seed=5)
        for i, start in enumerate(starts):
            if i:
                obs, info = env.reset()
            assert info["start"] == i and info["object"] == start.object_name
            np.testing.assert_array_equal(env.unwrapped.rollout.start.state, start.state)
            record, reward, terminated, truncated = _episode(env, ci_policy, obs, info)
            assert reward == float(record.success)
            assert truncated == (record.failure in ("timeout", "gripper never opened"))
            assert terminated != truncated
            records.append(record)
    finally:
        env.close()
    assert tuple(records) == expected
