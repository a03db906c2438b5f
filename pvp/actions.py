"""What an action commands: the one reading demos, replays and policies share.

An action row ``[dx, dy, dz, rx, ry, rz, gripper]`` (:mod:`pvp.reversal`) moves the
controller's *target* by the relative transform, ``T_{k+1} = T_k dT_k``, and sets the
gripper: closed for a command of at least one half, open below. The simulated robot executes
it in :func:`pvp.sim.actions.apply_action`.
"""

from __future__ import annotations

import numpy as np

from pvp.reversal import GRIPPER_CLOSED, GRIPPER_OPEN

GRIPPER_THRESHOLD = 0.5 * (GRIPPER_OPEN + GRIPPER_CLOSED)


def gripper_closed(action: np.ndarray) -> bool:
    """Whether an action commands the gripper closed (a policy's value is continuous)."""
    return bool(action[6] >= GRIPPER_THRESHOLD)
