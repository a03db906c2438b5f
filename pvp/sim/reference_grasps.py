"""Ground-truth grasps computed from object poses, for tests and the scene overview.

PvP itself plans grasps from the (noisy, miscalibrated) scene camera; these are the grasps a
perfect planner would return, so tests can set a known grasp depth or lateral error.
"""

from __future__ import annotations

import numpy as np

from pvp.errors import ConfigError
from pvp.se3 import angle_between, make_pose, pregrasp_of
from pvp.sim.config import PREGRASP_OFFSET
from pvp.sim.controller import CLOSING, ROTATION_COMPLIANT
from pvp.sim.robot import SimRobot
from pvp.sim.scene import Scene

_FLIP_Z = np.diag([-1.0, -1.0, 1.0])  # a parallel-jaw grasp is the same turned 180 deg about z


def nearest_symmetric(grasp: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Of a grasp and its 180-degree twin about the approach axis, the one nearer ``reference``.

    The Panda's last joint cannot turn the hand a full half-turn from every posture, so the
    twin closer to the current hand orientation is the reachable one.
    """
    twin = grasp.copy()
    twin[:3, :3] = grasp[:3, :3] @ _FLIP_Z
    if angle_between(twin[:3, :3], reference[:3, :3]) < angle_between(
        grasp[:3, :3], reference[:3, :3]
    ):
        return twin
    return grasp


def plate_rim_grasp(
    scene: Scene,
    name: str,
    depth: float = 0.018,
    lateral: float = 0.0,
    reference: np.ndarray | None = None,
) -> np.ndarray:
    """A top-rim grasp of a standing plate.

    Args:
        scene: The scene (its current state is used).
        name: The plate.
        depth: How far the plate's top edge reaches between the pads, measured from the
            fingertips, metres: the default holds a plate, a few millimetres pinch only the
            rim's crown.
        lateral: Offset along the closing axis (toward a tine), metres.
        reference: Pose whose orientation picks the reachable twin (default: the TCP's).

    Returns:
        The TCP pose (4x4): z approaches down the plate's face plane, y is the plate normal.
    """
    obj = scene.object(name)
    if obj.category != "plate" or scene.rack is None:
        raise ConfigError(f"{name} is not a plate standing in a rack; choose one of the plates")
    pose = scene.object_pose(name)
    centre, normal = pose[:3, 3], pose[:3, 2]
    up = np.array([0.0, 0.0, 1.0]) - np.dot([0.0, 0.0, 1.0], normal) * normal
    up /= np.linalg.norm(up)
    radius = next(p.diameter for p in scene.config.rack.plates if p.name == name) / 2
    z = -up
    y = normal
    x = np.cross(y, z)
    tcp = centre + up * radius + z * (depth - scene.hand.pad_length / 2) + y * lateral
    grasp = make_pose(tcp, np.column_stack([x, y, z]))
    return nearest_symmetric(grasp, scene.tcp_pose() if reference is None else reference)


def close_on(robot: SimRobot, grasp: np.ndarray, pre_open: float = 0.015) -> float:
    """Pre-open, approach through the pregrasp, and close compliantly (CCG) on ``grasp``.

    ``pre_open`` is the opening per finger before the approach: neighbouring plates stand
    8 cm apart, so the hand must not open fully. Returns the final pad distance.
    """
    robot.gripper_target = pre_open
    robot.wait(0.3)
    robot.move_to(pregrasp_of(grasp, PREGRASP_OFFSET))
    robot.move_to(grasp, speed=0.08)
    robot.set_stiffness(CLOSING)
    return robot.actuate_gripper(True)


def hold_reference_grasp(robot: SimRobot, name: str, lift: float = 0.05) -> None:
    """Grasp a standing plate at its rim (compliantly) and lift it slightly."""
    close_on(robot, plate_rim_grasp(robot.scene, name))
    robot.set_stiffness(ROTATION_COMPLIANT)
    robot.hold_current_pose()
    up = robot.scene.tcp_pose()
    up[2, 3] += lift
    robot.move_to(up, speed=0.1)
