"""The controller inside MuJoCo's step: the same simulation as a Python loop, step for step."""

import gc
import types

import mujoco
import numpy as np
import pytest

from pvp.errors import ArrayError, SimulationError
from pvp.sim import control_callback
from pvp.sim import scene as scene_module
from pvp.sim.reference_grasps import hold_reference_grasp
from pvp.sim.robot import PoseLogger, SimRobot
from pvp.sim.scene import build_scene


def _python_step(self: SimRobot, n: int = 1) -> None:
    """The per-step loop the callback replaces: torques from the MjData as it stands before
    each step, the gripper's slew, the step, then every hook that fell due."""
    d, m = self.data, self.model
    for _ in range(n):
        d.ctrl[:7] = self.controller.compute(d)
        delta = self.gripper_target - self._gripper_cmd
        if delta:
            max_step = self.gripper_speed * m.opt.timestep
            self._gripper_cmd += min(max(delta, -max_step), max_step)
            d.ctrl[self._gripper_actuator] = self._gripper_cmd
        mujoco.mj_step(m, d)
        now = d.time
        for hook in self._hooks:
            if now >= hook.next_time - 1e-9:
                hook.next_time += hook.period
                hook.fn(now)


def _python_follow(self: SimRobot, positions: np.ndarray, quats: np.ndarray) -> None:
    for pos, quat in zip(positions, quats, strict=True):
        self.controller.set_target_pos_quat(pos, quat)
        self.step()


def _stepped_in_python(robot: SimRobot) -> SimRobot:
    robot.step = types.MethodType(_python_step, robot)
    robot.follow = types.MethodType(_python_follow, robot)
    return robot


def _grasp_and_lift(robot: SimRobot) -> tuple[np.ndarray, ...]:
    """Close on a plate in the rack and lift it, logging the TCP at 120 Hz and the plate at
    a rate that does not divide the physics rate; returns everything that moved."""
    tcp_log = PoseLogger(robot, 120.0)
    tcp_log.start()
    plate_log: list[np.ndarray] = []
    robot.add_periodic(37.0, lambda t: plate_log.append(robot.scene.object_pose("red_plate")))
    hold_reference_grasp(robot, "red_plate")
    times, poses = tcp_log.stop()
    d = robot.data
    return (
        times, poses, np.asarray(plate_log), d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(),
        robot.controller.last_torque.copy(), np.array([d.time, robot._gripper_cmd]),
    )  # fmt: skip


def test_the_callback_steps_a_grasp_bit_for_bit_as_the_per_step_python_loop():
    reference = _grasp_and_lift(_stepped_in_python(SimRobot(build_scene())))
    robot = SimRobot(build_scene())
    got = _grasp_and_lift(robot)
    assert len(got[0]) > 100 and len(got[2]) > 30  # both hooks fired throughout
    assert robot.scene.object_pose("red_plate")[2, 3] > reference[2][0][2, 3] + 0.03  # lifted
    for expected, actual in zip(reference, got, strict=True):
        np.testing.assert_array_equal(actual, expected)


def test_forward_passes_between_runs_leave_ctrl_and_the_path_alone():
    robot = SimRobot(build_scene())
    reference = _stepped_in_python(SimRobot(build_scene()))
    start = robot.scene.tcp_pose()[:3, 3]
    path = start + np.linspace(0.0, 0.02, 40)[:, None] * [1.0, 0.0, 0.0]
    quats = np.tile(robot.controller._target_quat, (40, 1))
    for r in (robot, reference):
        r.wait(0.1)
        ctrl = r.data.ctrl.copy()
        r.follow(path[:20], quats[:20])
        ctrl = r.data.ctrl.copy()
        for _ in range(3):  # forward passes from Python mid-motion: new kinematics, same ctrl
            mujoco.mj_forward(r.model, r.data)
        np.testing.assert_array_equal(r.data.ctrl, ctrl)
        r.follow(path[20:], quats[20:])
    np.testing.assert_array_equal(robot.data.qpos, reference.data.qpos)
    np.testing.assert_array_equal(robot.controller.target_pos, path[-1])


def test_two_robots_stepped_in_turn_move_as_each_would_alone():
    alone = SimRobot(build_scene())
    first, second = SimRobot(build_scene()), SimRobot(build_scene())
    target = alone.scene.tcp_pose()
    target[:3, 3] += [0.03, -0.02, 0.01]
    for robot in (alone, first):
        robot.move_to(target)
    for _ in range(5):
        second.wait(0.05)  # its runs use the same callback on other data
        first.wait(0.05)
        alone.wait(0.05)
    np.testing.assert_array_equal(first.data.qpos, alone.data.qpos)
    assert not np.array_equal(second.data.qpos, alone.data.qpos)


def test_a_step_mujoco_cannot_take_raises_and_the_robot_steps_on_after_a_reset(monkeypatch):
    # The binding's mj_step still runs every step, so MuJoCo's fatal errors stay exceptions.
    monkeypatch.setattr(scene_module, "ARENA_BYTES", 21 * 2**20)
    robot = SimRobot(build_scene())
    m, d = robot.model, robot.data
    for k, name in enumerate(list(robot.scene.objects)[:2]):
        joint = m.body(name).jntadr[0]
        d.qpos[m.jnt_qposadr[joint] : m.jnt_qposadr[joint] + 7] = [
            0.45, 0.0, 0.05 + 0.012 * k, 1.0, 0.0, 0.0, 0.0,
        ]  # fmt: skip
    with pytest.raises(mujoco.FatalError, match="stack"):
        robot.wait(0.4)
    robot.reset()
    before = robot.scene.tcp_pose()
    robot.wait(0.2)
    assert np.linalg.norm(robot.scene.tcp_pose()[:3, 3] - before[:3, 3]) < 1e-3


def test_a_dropped_robot_gives_its_slot_back():
    robot = SimRobot(build_scene())
    slot = robot._runner.slot  # counting all slots would also see other robots collected now
    assert control_callback._TABLE[slot] != 0
    del robot
    gc.collect()
    assert control_callback._TABLE[slot] == 0


def test_more_robots_than_slots_is_a_one_line_error(monkeypatch):
    monkeypatch.setattr(control_callback, "_TABLE", np.ones(control_callback.MAX_RUNNERS, int))
    with pytest.raises(SimulationError, match="robots alive at once"):
        SimRobot(build_scene())


def test_a_path_of_the_wrong_shape_is_a_one_line_error():
    robot = SimRobot(build_scene())
    with pytest.raises(ArrayError, match=r"positions \(S, 3\) and quaternions \(S, 4\)"):
        robot.follow(np.zeros((5, 3)), np.zeros((4, 4)))


def test_a_motion_cut_short_by_an_error_leaves_the_target_where_it_had_reached():
    robot = SimRobot(build_scene())
    start = robot.scene.tcp_pose()[:3, 3]
    path = start + np.linspace(0.0, 0.03, 100)[:, None] * [0.0, 1.0, 0.0]
    quats = np.tile(robot.controller._target_quat, (100, 1))

    def stop(_t: float) -> None:
        raise KeyboardInterrupt

    hook = robot.add_periodic(50.0, stop)
    hook.next_time = robot.time + 0.05  # due after the 25th step
    with pytest.raises(KeyboardInterrupt):
        robot.follow(path, quats)
    robot.remove_periodic(hook)
    robot.wait(0.2)  # later steps hold that target: the rest of the path is dropped
    np.testing.assert_array_equal(robot.controller.target_pos, path[24])
