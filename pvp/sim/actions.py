"""What an action does to the simulated robot: one execution for demos, replays, policies.

An action row (:mod:`pvp.actions`) moves the controller's *target* by its relative transform,
interpolated over one policy period (linear in translation, slerp in rotation, every physics
step), and sets the gripper. Composing from the target, not the measured pose, keeps a held
object's weight (the arm sags a few millimetres under it) from adding up step after step.
"""

from __future__ import annotations

import numpy as np

from pvp import se3
from pvp.actions import gripper_closed
from pvp.reversal import action_to_transform
from pvp.sim.panda import FINGER_CLOSED_TARGET, FINGER_OPEN_TARGET
from pvp.sim.robot import SimRobot


def controller_target(robot: SimRobot) -> np.ndarray:
    """The controller's current TCP target (4, 4)."""
    c = robot.controller
    return se3.make_pose(c.target_pos.copy(), c.target_rot.copy())


def apply_action(robot: SimRobot, action: np.ndarray, dt: float) -> None:
    """Execute one action over ``dt`` seconds of simulation.

    Args:
        robot: The running robot; its controller target is where the action starts.
        action: (7,) ``[dx, dy, dz, rx, ry, rz, gripper]``.
        dt: The policy period, seconds.
    """
    action = np.asarray(action, dtype=float)
    steps = max(1, round(dt / robot.dt))
    start = controller_target(robot)
    goal = start @ action_to_transform(action)
    robot.gripper_target = FINGER_CLOSED_TARGET if gripper_closed(action) else FINGER_OPEN_TARGET
    fractions = np.arange(1, steps + 1) / steps
    positions, quats = se3.PoseInterpolator(start, goal).pos_quats(fractions)
    robot.follow(positions, quats)
