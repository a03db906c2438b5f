"""Policy rollouts: the evaluation loop and the data agree on what an action means."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from pvp.collection.config import CollectionConfig
from pvp.collection.run import collect
from pvp.dataset import Episode, open_dataset
from pvp.errors import ConfigError
from pvp.evaluation.rollout import EvalStart, RolloutConfig, run_rollout
from pvp.se3 import pose_from_pos_quat
from pvp.sim import world as world_module
from pvp.sim.placement import placement_status
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene
from pvp.sim.sensors import WristCamera
from pvp.sim.world import SimWorld


class ReplayPolicy:
    """A test double: acts out a stored demo's actions, one per call, ignoring the frames."""

    def __init__(self, actions: np.ndarray, gripper: float | None = None) -> None:
        self.actions = np.array(actions, dtype=float)
        if gripper is not None:
            self.actions[:, 6] = gripper
        self.k = 0
        self.frames: list[np.ndarray] = []

    def reset(self, seed: int) -> None:
        self.k = 0
        self.frames.clear()

    def act(self, frame: np.ndarray) -> np.ndarray:
        self.frames.append(frame)
        row = self.actions[min(self.k, len(self.actions) - 1)]
        self.k += 1
        return row


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Episode:
    out = tmp_path_factory.mktemp("eval") / "pvp.hdf5"
    collect(CollectionConfig(seed=3, noise=True), 1, out)
    return open_dataset(out).episode(0)


@pytest.fixture(scope="module")
def world():
    scene = build_scene(CollectionConfig().scene)
    robot = SimRobot(scene)
    wrist = WristCamera(scene)
    yield robot, wrist
    wrist.close()


def start_of(demo: Episode, world) -> EvalStart:
    robot, _ = world
    robot.reset(np.asarray(demo.states[0]))
    name = str(demo.attrs["object"])
    taken = tuple(
        str(placement_status(robot.scene, other).target)
        for other, obj in robot.scene.objects.items()
        if other != name and obj.movable
    )
    q = demo.obs["target_pose"][0]
    target = pose_from_pos_quat(q[:3], q[3:])
    home = str(demo.attrs["placed_target"])
    return EvalStart(0, 11, name, home, demo.states[0], target, taken, robot.scene.config)


def test_a_policy_that_replays_a_demo_places_from_its_start(demo, world):
    robot, wrist = world
    policy = ReplayPolicy(demo.actions)
    record = run_rollout(SimWorld(robot, wrist), policy, start_of(demo, world))
    assert record.success, record.reason
    assert record.own_target and record.target == demo.attrs["placed_target"]
    assert record.steps == demo.num_samples  # it ends with the demo's N release steps
    assert record.release_step == demo.num_samples - 5
    # The policy saw what the demo recorded. (A restored state renders the current pose; a
    # frame taken after a physics step shows the step's start, so the first frame may differ
    # by one 2 ms step of motion.)
    for seen, stored in zip(policy.frames, demo.obs["wrist_rgb"], strict=False):
        differ = np.abs(seen.astype(int) - stored.astype(int)) > 1
        assert differ.mean() < 0.01


def test_a_policy_that_never_opens_the_gripper_fails(demo, world):
    robot, wrist = world
    policy = ReplayPolicy(demo.actions, gripper=1.0)
    record = run_rollout(
        SimWorld(robot, wrist), policy, start_of(demo, world), RolloutConfig(horizon=45)
    )
    assert not record.success
    assert record.failure == "gripper never opened" and record.release_step == -1


def test_a_policy_that_lets_go_in_the_air_misplaces(demo, world):
    robot, wrist = world
    policy = ReplayPolicy(np.zeros((1, 7)))  # stay put, gripper open
    record = run_rollout(SimWorld(robot, wrist), policy, start_of(demo, world))
    assert not record.success and record.release_step == 0
    # Where a dropped plate comes to rest is the physics' call; every outcome is a placement
    # failure, never the gripper's or the clock's.
    assert record.failure in ("misplaced", "wrong angle", "not resting", "slot taken")


def test_a_plate_put_where_another_stands_is_not_placed(demo, world):
    robot, wrist = world
    start = start_of(demo, world)
    crowded = dataclasses.replace(start, taken=(*start.taken, start.home))
    record = run_rollout(SimWorld(robot, wrist), ReplayPolicy(demo.actions), crowded)
    assert not record.success and record.failure == "slot taken"


def test_a_rollout_the_physics_cannot_step_fails_and_the_next_starts_afresh(
    demo, world, monkeypatch
):
    robot, wrist = world
    calls = []

    def overflows_on_the_third(robot, action, dt):
        calls.append(1)
        if len(calls) == 3:
            raise mujoco.FatalError("mj_stackAlloc: out of memory, stack overflow\n nefc = 1331")
        real(robot, action, dt)

    real = world_module.apply_action
    monkeypatch.setattr(world_module, "apply_action", overflows_on_the_third)
    start = start_of(demo, world)
    failed = run_rollout(SimWorld(robot, wrist), ReplayPolicy(demo.actions), start)
    assert not failed.success and failed.failure == "physics failure"
    assert failed.reason == "physics failure: mj_stackAlloc: out of memory, stack overflow"
    assert failed.steps == 2 and failed.target == ""
    record = run_rollout(SimWorld(robot, wrist), ReplayPolicy(demo.actions), start)
    assert record.success, record.reason
    assert record.steps == demo.num_samples


def test_a_replayed_demo_through_the_environment_is_rewarded_and_judged_as_eval_judges(demo, world):
    from pvp.evaluation.env import PlaceEnv

    robot, wrist = world
    start = start_of(demo, world)
    expected = run_rollout(SimWorld(robot, wrist), ReplayPolicy(demo.actions), start)
    with PlaceEnv() as env:
        obs, info = env.reset(options={"start": start})
        assert obs["gripper"][0] == 1.0  # the start holds the plate
        policy, rewards = ReplayPolicy(demo.actions), []
        policy.reset(info["policy_seed"])
        while True:
            obs, reward, terminated, truncated, info = env.step(policy.act(obs["wrist"][-1]))
            rewards.append(reward)
            if terminated or truncated:
                break
    assert info["rollout"] == expected and expected.success
    assert terminated and not truncated
    assert rewards == [0.0] * (len(rewards) - 1) + [1.0]
    assert obs["gripper"][0] == 0.0  # released


def test_a_hook_takes_the_rollout_over_between_steps(demo, world):
    from pvp.evaluation.rollout import Rollout, drive

    robot, wrist = world
    rollout = Rollout(SimWorld(robot, wrist), start_of(demo, world))
    taken = drive(rollout, ReplayPolicy(demo.actions), hook=lambda r, _action: r.steps == 7)
    assert taken and rollout.steps == 7 and not rollout.done
    with pytest.raises(ConfigError):
        rollout.record()  # not judged while someone else is acting
    for action in demo.actions[7:]:  # whoever took over acts on, to the demo's release
        rollout.step(action)
    assert rollout.done and rollout.record().success
