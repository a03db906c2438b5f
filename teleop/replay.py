"""Replaying a stored demonstration open loop, as a policy would execute its actions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvp.dataset import Episode
from pvp.placement import PlacementResult, check_placement
from pvp.reversal import GRIPPER_CLOSED, compose_actions
from pvp.se3 import PoseInterpolator, pose_from_pos_quat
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

    The actions are composed from the first recorded pose (``T_{k+1} = T_k dT_k``); during
    each step the controller target moves linearly from ``T_k`` to ``T_{k+1}`` and the
    gripper takes the action's command. The controller runs as while teaching: stiff, its
    null-space posture the arm's joints at the start (a teaching session starts from the arm
    where it is), not whatever posture the controller last had.
    """
    robot.reset(np.asarray(episode.states[0]))
    robot.set_stiffness(STIFF)
    robot.controller.posture[:] = robot.data.qpos[robot.scene.arm_qpos_adr]
    ee = np.asarray(episode.obs["ee_pose"][0])
    start = pose_from_pos_quat(ee[:3], ee[3:])
    poses = compose_actions(start, np.asarray(episode.actions))
    robot.set_gripper(bool(episode.obs["gripper"][0, 0] == GRIPPER_CLOSED))
    steps = max(1, round(dt / robot.dt))
    worst = 0.0
    for k, action in enumerate(episode.actions):
        robot.set_gripper(bool(action[6] == GRIPPER_CLOSED))
        between = PoseInterpolator(poses[k], poses[k + 1])
        for i in range(1, steps + 1):
            robot.set_target_pos_quat(*between.pos_quat(i / steps))
            robot.step()
        worst = max(
            worst, float(np.linalg.norm(robot.scene.tcp_pose()[:3, 3] - poses[k + 1][:3, 3]))
        )
    return ReplayResult(check_placement(robot, plate), worst)
