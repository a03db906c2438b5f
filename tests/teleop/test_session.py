"""Teaching session without a browser: tracking, reach limits, recording algebra, replay."""

from __future__ import annotations

import numpy as np
import pytest

from pvp.collection.start import Unretrieved, pick_up
from pvp.dataset import DatasetMeta, DatasetWriter, open_dataset
from pvp.reversal import compose_actions
from pvp.se3 import angle_between, rotvec_to_matrix
from pvp.sim.placement import check_placement, plate_bottom
from pvp.sim.world import SimWorld
from teleop.errors import TeachingError
from teleop.ik import ArmIK
from teleop.replay import replay_episode
from teleop.session import TeachingSession, recording_to_episode
from teleop.simulated_teacher import SimulatedTeacher


def test_ik_matches_scene_forward_kinematics(robot) -> None:
    robot.reset()
    ik = ArmIK(tuple(robot.model.body("link0").pos))
    q = robot.data.qpos[robot.scene.arm_qpos_adr].copy()
    assert np.abs(ik.forward(q) - robot.scene.tcp_pose()).max() < 1e-6
    far = robot.scene.tcp_pose()
    far[:3, 3] += [2.0, 0.0, 0.0]
    assert not ik.solve(far, q).converged


@pytest.mark.parametrize(
    "offset, rotvec",
    [((0.05, 0.0, 0.0), (0.0, 0.0, 0.0)), ((0.0, 0.08, -0.06), (0.0, 0.0, 0.3))],
)
def test_moving_target_moves_tcp(robot, offset, rotvec) -> None:
    robot.reset()
    session = TeachingSession(SimWorld(robot))
    try:
        target = robot.scene.tcp_pose()
        target[:3, 3] += offset
        target[:3, :3] = rotvec_to_matrix(np.array(rotvec)) @ target[:3, :3]
        session.set_target(target)
        session.advance(1.0)
        tcp = robot.scene.tcp_pose()
        assert np.linalg.norm(tcp[:3, 3] - target[:3, 3]) < 0.005
        assert np.degrees(angle_between(tcp[:3, :3], target[:3, :3])) < 2.0
        assert session.reachable
    finally:
        session.close()
        session.world.close()


def test_out_of_reach_target_keeps_last_good_pose(robot) -> None:
    robot.reset()
    session = TeachingSession(SimWorld(robot))
    try:
        good = robot.scene.tcp_pose()
        good[:3, 3] += [0.0, 0.05, 0.0]
        session.set_target(good)
        session.advance(0.8)
        bad = good.copy()
        bad[:3, 3] += [1.5, 0.0, 0.5]  # far outside the Panda's 0.855 m reach
        session.set_target(bad)
        session.advance(0.8)
        assert not session.reachable
        assert "out of reach" in session.status
        assert np.allclose(session.last_good_target, good)
        assert np.linalg.norm(robot.scene.tcp_pose()[:3, 3] - good[:3, 3]) < 0.005
        session.set_target(good)  # back in reach: the status clears
        session.advance(0.1)
        assert session.reachable and "out of reach" not in session.status
    finally:
        session.close()
        session.world.close()


def test_session_keeps_steering_after_the_clock_is_reset(robot) -> None:
    # A reset puts sim time back; the IK tick must not wait for the old clock to come round.
    robot.reset()
    session = TeachingSession(SimWorld(robot))
    try:
        session.advance(2.0)
        session.release_arm()
        robot.reset()
        session.sync_to_arm()
        target = robot.scene.tcp_pose()
        target[:3, 3] += [0.0, 0.05, 0.0]
        session.set_target(target)
        session.advance(1.0)
        assert np.linalg.norm(robot.scene.tcp_pose()[:3, 3] - target[:3, 3]) < 0.005
    finally:
        session.close()
        session.world.close()


def test_stop_without_record_is_an_error(robot) -> None:
    robot.reset()
    session = TeachingSession(SimWorld(robot))
    try:
        with pytest.raises(TeachingError):
            session.stop_recording()
    finally:
        session.close()
        session.world.close()


def _successful_demo(bundle, session):
    """A simulated demo that placed the plate (most do; try a few seeds)."""
    robot = bundle.robot
    for seed in range(8):
        session.release_arm()
        bundle.reset_scene()
        rng = np.random.default_rng(seed)
        start = pick_up(bundle, "green_plate", rng)
        if isinstance(start, Unretrieved):  # the start's pick-up failed: not a demo
            continue
        session.sync_to_arm()
        rec = SimulatedTeacher(rng=rng).demonstrate(session, start)
        placed = check_placement(robot, "green_plate")
        if placed.success:
            return rec, placed
    pytest.fail("no simulated demo placed the plate in 8 tries")


@pytest.fixture(scope="module")
def saved_demo(bundle, tmp_path_factory):
    """One simulated demo that placed the plate, saved to a dataset."""
    robot = bundle.robot
    bundle.reset_scene()
    session = TeachingSession(SimWorld(robot))
    try:
        rec, placed = _successful_demo(bundle, session)
        final_bottom = plate_bottom(robot.scene, "green_plate")
        path = tmp_path_factory.mktemp("kin") / "kin.hdf5"
        meta = DatasetMeta("kinesthetic", "simulated", "dishrack", False, 3, {})
        session.save(DatasetWriter(path, meta), rec, {"plate": "green_plate"})
    finally:
        session.close()
        session.world.close()
    return rec, placed, final_bottom, path


def test_recorded_demo_composes_back_to_its_poses_and_round_trips(saved_demo) -> None:
    rec, _, _, path = saved_demo
    recorded = recording_to_episode(rec)
    actions, states, obs = recorded.actions, recorded.states, recorded.obs
    T = actions.shape[0]
    assert len(rec.times) - 1 == T and states.shape[0] == T
    assert obs["wrist_rgb"].shape == (T, 128, 128, 3)
    # Composing the actions from the first pose gives back every recorded pose.
    composed = compose_actions(rec.poses[0], actions)
    assert np.abs(composed - rec.poses).max() < 1e-9
    # The gripper opens once, and the last action has it open.
    assert actions[0, 6] == 1.0 and actions[-1, 6] == 0.0
    assert np.count_nonzero(np.diff(actions[:, 6])) == 1
    episode = open_dataset(path).episode(0)
    np.testing.assert_array_equal(episode.actions, actions)
    assert episode.attrs["plate"] == "green_plate"


def test_recorded_demo_replays_to_the_same_placement(robot, saved_demo) -> None:
    _, placed, final_bottom, path = saved_demo
    result = replay_episode(SimWorld(robot), open_dataset(path).episode(0), "green_plate")
    assert result.placement.success, result.placement.reason
    assert result.placement.target == placed.target
    # Replay tolerance: the plate's lowest rim point (what the slot holds; the plate may lean
    # the other way against the tines) ends within 1.5 cm of where the demo left it, in the
    # same slot.
    replayed = plate_bottom(robot.scene, "green_plate")
    assert np.linalg.norm(replayed - final_bottom) < 0.015
