"""Replaying a stored demonstration open loop, as a policy would execute its actions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvp.actions import apply_action, controller_target
from pvp.dataset import Episode
from pvp.placement import PlacementResult, check_placement
from pvp.reversal import GRIPPER_CLOSED, compose_actions
from pvp.se3 import pose_from_pos_quat
from pvp.sim.controller import STIFF
from pvp.sim.robot import SimRobot


@dataclass(frozen=True)
class ReplayResult:
    """How a replay ended.

    Attributes:
        placement: The placement test after the last action.
        max_tracking_error: Largest TCP distance from the composed pose at a step end, m.
    """

    placement: PlacementResult
    max_tracking_error: float


def replay_episode(robot: SimRobot, episode: Episode, plate: str, dt: float = 0.2) -> ReplayResult:
    """Restore the episode's first state and execute its actions, one per ``dt``.

    The controller target starts at the first recorded pose and each action is executed by
    :func:`pvp.actions.apply_action`, as a policy's would be. The controller runs as while
    teaching: stiff, its null-space posture the arm's joints at the start (a teaching session
    starts from the arm where it is), not whatever posture the controller last had.
    """
    robot.reset(np.asarray(episode.states[0]))
    robot.set_stiffness(STIFF)
    robot.controller.posture[:] = robot.data.qpos[robot.scene.arm_qpos_adr]
    ee = np.asarray(episode.obs["ee_pose"][0])
    robot.set_target(pose_from_pos_quat(ee[:3], ee[3:]))
    poses = compose_actions(controller_target(robot), np.asarray(episode.actions))
    robot.set_gripper(bool(episode.obs["gripper"][0, 0] == GRIPPER_CLOSED))
    worst = 0.0
    for k, action in enumerate(episode.actions):
        apply_action(robot, action, dt)
        worst = max(
            worst, float(np.linalg.norm(robot.scene.tcp_pose()[:3, 3] - poses[k + 1][:3, 3]))
        )
    return ReplayResult(check_placement(robot, plate), worst)
