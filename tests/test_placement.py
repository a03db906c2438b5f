"""The placement judgement of the scene as it is: released, resting and in a valid target."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pvp.outcomes import PLACEMENT_FAULTS, FailureMode
from pvp.placement import MAX_REST_SPEED
from pvp.se3 import pregrasp_of
from pvp.sim.config import PREGRASP_OFFSET, SceneConfig
from pvp.sim.placement import placement_now, placement_status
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
    assert result.fault == "not resting"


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
    assert result.fault == "not resting"


def test_a_result_carries_a_fault_exactly_when_it_failed():
    from pvp.placement import PlacementResult

    assert PlacementResult(True, "slot_1").fault is None
    tilted = PlacementResult(False, None, "any words", FailureMode.WRONG_ANGLE)
    assert tilted.fault is FailureMode.WRONG_ANGLE
    for bad in (
        (False, None, "no fault"),
        (True, "slot_1", "", FailureMode.WRONG_ANGLE),
        (False, None, "ended before judging", FailureMode.TIMEOUT),  # not the judge's to name
    ):
        with pytest.raises(ValueError, match="fault"):
            PlacementResult(*bad)


def test_the_judges_faults_are_failure_modes_a_rollout_record_holds_as_they_are():
    from pvp.evaluation.rollout import RolloutRecord

    assert set(FailureMode) > PLACEMENT_FAULTS
    for fault in PLACEMENT_FAULTS:
        record = RolloutRecord(0, 0, "green_plate", "slot_1", False, "", False, 3, 1, fault, "")
        assert record.failure is fault


def test_a_plate_laid_flat_is_tilted_and_one_beside_the_rack_misplaced() -> None:
    scene = build_scene()
    m, d = scene.model, scene.data
    adr = int(m.jnt_qposadr[m.body("green_plate").jntadr[0]])
    upright = d.qpos[adr : adr + 7].copy()
    turned = np.zeros(4)
    quarter_about_x = np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])
    mujoco.mju_mulQuat(turned, quarter_about_x, upright[3:])  # its face turned to the sky
    d.qpos[adr + 3 : adr + 7] = turned
    mujoco.mj_forward(m, d)
    assert placement_status(scene, "green_plate").fault is FailureMode.WRONG_ANGLE
    d.qpos[adr : adr + 7] = upright
    d.qpos[adr] += 0.5  # upright, half a metre off the rack
    mujoco.mj_forward(m, d)
    result = placement_status(scene, "green_plate")
    assert (result.success, result.fault) == (False, FailureMode.MISPLACED)


def test_an_object_without_a_target_is_misplaced_and_the_reason_names_its_task() -> None:
    scene = build_scene(SceneConfig(task="table"))
    mujoco.mj_forward(scene.model, scene.data)
    result = placement_status(scene, "coaster")  # a fixed part of the setting: no target
    assert not result.success and result.fault is FailureMode.MISPLACED
    assert result.reason == "coaster has no target in the table task"
