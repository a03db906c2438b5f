"""Replaying a stored demonstration open loop, as a policy would execute its actions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvp.dataset import Episode
from pvp.placement import PlacementResult
from pvp.reversal import GRIPPER_CLOSED, compose_actions
from pvp.se3 import pose_from_pos_quat
from pvp.world import World


@dataclass(frozen=True)
class ReplayResult:
    """How a replay ended.

    Attributes:
        placement: The placement test after the last action.
        max_tracking_error: Largest TCP distance from the composed pose at a step end, m.
    """

    placement: PlacementResult
    max_tracking_error: float


def replay_episode(world: World, episode: Episode, plate: str, dt: float = 0.2) -> ReplayResult:
    """Restore the episode's first state and execute its actions, one per ``dt``.

    The controller target starts at the first recorded pose and each action is executed by
    :meth:`~pvp.world.World.act`, as a policy's would be. The controller runs as while
    teaching: stiff, its null-space posture the arm's joints at the start (a teaching session
    starts from the arm where it is), not whatever posture the controller last had.
    """
    ee = np.asarray(episode.obs["ee_pose"][0])
    world.reset_to(np.asarray(episode.states[0]), pose_from_pos_quat(ee[:3], ee[3:]))
    world.hold_posture()
    poses = compose_actions(world.target_pose(), np.asarray(episode.actions))
    world.set_gripper(bool(episode.obs["gripper"][0, 0] == GRIPPER_CLOSED))
    worst = 0.0
    for k, action in enumerate(episode.actions):
        world.act(action, dt)
        worst = max(worst, float(np.linalg.norm(world.tcp_pose()[:3, 3] - poses[k + 1][:3, 3])))
    return ReplayResult(world.judge(plate), worst)
