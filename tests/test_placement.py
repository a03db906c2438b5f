"""The placement judgement of the scene as it is: released, resting and in a valid target."""

from __future__ import annotations

import mujoco
import numpy as np

from pvp.placement import MAX_REST_SPEED, placement_now, placement_status
from pvp.se3 import pregrasp_of
from pvp.sim.config import PREGRASP_OFFSET
from pvp.sim.reference_grasps import plate_rim_grasp
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene


def test_a_plate_standing_in_its_slot_is_placed_and_judging_moves_nothing() -> None:
    scene = build_scene()
    before, t0 = scene.get_state().copy(), scene.data.time
    result = placement_now(scene, "green_plate")
    assert result.success and result.target == placement_status(scene, "green_plate").target
    assert scene.data.time == t0
    np.testing.assert_array_equal(scene.get_state(), before)


def test_a_plate_moving_through_its_slot_is_not_placed() -> None:
    scene = build_scene()
    m, d = scene.model, scene.data
    dof = int(m.jnt_dofadr[m.body("green_plate").jntadr[0]])
    d.qvel[dof + 2] = 5 * MAX_REST_SPEED  # straight up, from where it stands
    mujoco.mj_forward(m, d)
    assert placement_status(scene, "green_plate").success  # where it is: in the slot
    result = placement_now(scene, "green_plate")
    assert not result.success and "moving" in result.reason


def test_a_plate_the_fingers_hold_in_its_slot_is_not_placed() -> None:
    scene = build_scene()
    robot = SimRobot(scene)
    grasp = plate_rim_grasp(scene, "green_plate")
    robot.gripper_target = 0.015
    robot.move_to(pregrasp_of(grasp, PREGRASP_OFFSET), settle=0.1)
    robot.move_to(grasp, speed=0.08, settle=0.1)
    robot.actuate_gripper(True)
    assert placement_status(scene, "green_plate").success  # still standing in the slot
    result = placement_now(scene, "green_plate")
    assert not result.success and "fingers" in result.reason
