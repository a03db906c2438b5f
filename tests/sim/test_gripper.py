"""The gripper: how far a finger runs when the object it presses on is suddenly gone."""

import mujoco
import numpy as np

from pvp.se3 import pregrasp_of
from pvp.sim.config import PREGRASP_OFFSET
from pvp.sim.controller import MINIMAL, ROTATION_COMPLIANT
from pvp.sim.reference_grasps import plate_rim_grasp
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene


def test_a_finger_that_loses_its_contact_runs_less_than_a_millimetre_in_one_step():
    # A pad's contact can go slack for one solver step while a plate is carried. The drive
    # then throws the finger at the plate with its full 20 N; how far it gets in that step
    # decides whether the stiff contact pushes it back or jams it inside the plate.
    scene = build_scene()
    robot = SimRobot(scene)
    grasp = plate_rim_grasp(scene, "green_plate")
    robot.gripper_target = 0.012
    robot.move_to(pregrasp_of(grasp, PREGRASP_OFFSET), speed=0.4)
    robot.move_to(grasp)
    robot.set_stiffness(MINIMAL)
    robot.actuate_gripper(True)
    robot.set_stiffness(ROTATION_COMPLIANT)
    held = scene.finger_opening()
    assert held > 0.012  # the pads rest on the plate's faces

    # Take the plate away between two steps.
    model, data = scene.model, scene.data
    adr = model.jnt_qposadr[model.joint("green_plate_free").id]
    data.qpos[adr : adr + 3] += np.array([0.0, 0.0, 1.0])
    mujoco.mj_forward(model, data)
    robot.step()
    per_finger = (held - scene.finger_opening()) / 2
    assert 0.0 < per_finger < 0.001, f"a finger ran {per_finger * 1e3:.2f} mm in one step"
