"""Placing by reversing (PvP Section III): retrieval poses -> place actions.

The retrieval trajectory is logged at a high rate (about 120 Hz) with timestamps. It is
downsampled to the policy rate by nearest timestamp, reversed into a place trajectory, and
turned into relative-pose actions ``dT_i = T_{M-i}^-1 T_{M-i-1}`` with the gripper closed,
followed by ``N`` release steps (identity pose, gripper open).

Action rows are ``[dx, dy, dz, rx, ry, rz, gripper]``: the translation and rotation vector of
``dT`` expressed in the frame of the pose the action starts from, so that rolling the actions
out is ``T_{k+1} = T_k @ dT_k``. Gripper 1 means closed, 0 means open.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pvp import se3
from pvp.errors import ArrayError, ConfigError
from pvp.timing import POLICY_DT, RELEASE_STEPS

ACTION_DIM = 7  # [dx, dy, dz, rx, ry, rz, gripper]
GRIPPER_CLOSED = 1.0  # an action's gripper entry: the command, not a finger position
GRIPPER_OPEN = 0.0

# Slack (seconds) on ceil((t_M - t_0) / dt) and on nearest-timestamp ties: 0.6 / 0.2 is
# 2.9999999999999996 in floats and must give 3, and 0.6000000000000001 / 0.2 must not give 4.
_TIME_TOL = 1e-9


@dataclass(frozen=True)
class ReversalConfig:
    """Settings of the reversal step.

    Attributes:
        dt: Policy period in seconds (the paper uses 0.2 s, i.e. 5 Hz); must be in (0, 10].
        release_steps: Steps of identity pose with the gripper open appended after the
            reversed trajectory (the paper's N = 5); must be in [0, 1000].
    """

    dt: float = POLICY_DT
    release_steps: int = RELEASE_STEPS

    def __post_init__(self) -> None:
        if not isinstance(self.dt, (int, float)) or isinstance(self.dt, bool):
            raise ConfigError(f"dt must be a number in (0, 10] seconds, got {self.dt!r}")
        if not (math.isfinite(self.dt) and 0.0 < self.dt <= 10.0):
            raise ConfigError(f"dt must be in (0, 10] seconds, got {self.dt}")
        if not isinstance(self.release_steps, int) or isinstance(self.release_steps, bool):
            raise ConfigError(
                f"release_steps must be an integer in [0, 1000], got {self.release_steps!r}"
            )
        if not 0 <= self.release_steps <= 1000:
            raise ConfigError(f"release_steps must be in [0, 1000], got {self.release_steps}")


def _check_poses(poses: np.ndarray, name: str = "poses") -> np.ndarray:
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ArrayError(f"{name} must have shape (K, 4, 4), got {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise ArrayError(f"{name} contains non-finite values")
    return poses


def downsample_nearest(
    times: np.ndarray, poses: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Resample a timestamped pose log onto a regular grid by nearest timestamp.

    Args:
        times: Timestamps (M+1,), strictly increasing, in seconds.
        poses: Poses (M+1, 4, 4) logged at ``times``.
        dt: Grid period in seconds (> 0).

    Returns:
        ``(grid, poses_bar)``: the grid times ``k * dt`` for ``k = 0..M_bar`` relative to
        ``times[0]`` (shape (M_bar+1,)), and for each the logged pose whose timestamp is
        nearest to ``times[0] + k * dt`` (shape (M_bar+1, 4, 4); ties go to the earlier
        sample). ``M_bar = ceil((t_M - t_0) / dt)``, so the last grid point may lie past the
        log, in which case it takes the final pose.

    Raises:
        ArrayError: Fewer than 2 samples, mismatched shapes, non-finite or non-increasing
            timestamps.
        ConfigError: A non-positive ``dt``.
    """
    times = np.asarray(times, dtype=float)
    poses = _check_poses(poses)
    if times.ndim != 1 or times.shape[0] != poses.shape[0]:
        raise ArrayError(
            f"times must have shape ({poses.shape[0]},) to match poses, got {times.shape}"
        )
    if times.shape[0] < 2:
        raise ArrayError(f"need at least 2 timestamped poses, got {times.shape[0]}")
    if not np.all(np.isfinite(times)):
        raise ArrayError("times contains non-finite values")
    if np.any(np.diff(times) <= 0.0):
        bad = int(np.argmax(np.diff(times) <= 0.0))
        raise ArrayError(
            f"times must be strictly increasing; times[{bad + 1}] = {times[bad + 1]} "
            f"<= times[{bad}] = {times[bad]}"
        )
    if not (math.isfinite(dt) and dt > 0.0):
        raise ConfigError(f"dt must be > 0, got {dt}")

    m_bar = max(math.ceil((times[-1] - times[0]) / dt - _TIME_TOL), 1)
    grid = np.arange(m_bar + 1) * dt
    targets = times[0] + grid
    # First index with times[idx] >= target; the nearest sample is idx - 1 or idx.
    hi = np.clip(np.searchsorted(times, targets, side="left"), 1, len(times) - 1)
    lo = hi - 1
    # Ties (to within round-off, so that 0.2 - 0.1 vs 0.3 - 0.2 counts as one) go earlier.
    take_lo = (targets - times[lo]) <= (times[hi] - targets) + _TIME_TOL
    idx = np.where(take_lo, lo, hi)
    return grid, poses[idx].copy()


def place_poses(poses_bar: np.ndarray) -> np.ndarray:
    """The place trajectory: the downsampled retrieval poses in reverse order (K, 4, 4)."""
    return _check_poses(poses_bar, "poses_bar")[::-1].copy()


def relative_actions(place: np.ndarray) -> np.ndarray:
    """Relative transforms between consecutive poses of a place trajectory.

    With ``place = (T_M, ..., T_0)`` (retrieval indices), ``dT_i = T_{M-i}^-1 T_{M-i-1}``.

    Args:
        place: Place poses (K, 4, 4), K >= 1.

    Returns:
        Relative transforms (K-1, 4, 4): ``place[i]^-1 @ place[i+1]``.
    """
    place = _check_poses(place, "place")
    out = np.empty((max(place.shape[0] - 1, 0), 4, 4))
    for i in range(out.shape[0]):
        out[i] = se3.relative(place[i], place[i + 1])
    return out


def action_vectors(relative: np.ndarray, gripper: np.ndarray) -> np.ndarray:
    """Encode relative transforms and gripper commands as action rows.

    Args:
        relative: Relative transforms (K, 4, 4).
        gripper: Gripper commands (K,), each 0 (open) or 1 (closed).

    Returns:
        Actions (K, 7) float64: ``[dx, dy, dz, rx, ry, rz, gripper]``.
    """
    relative = _check_poses(relative, "relative")
    gripper = np.asarray(gripper, dtype=float)
    if gripper.shape != (relative.shape[0],):
        raise ArrayError(f"gripper must have shape ({relative.shape[0]},), got {gripper.shape}")
    if not np.all((gripper == GRIPPER_OPEN) | (gripper == GRIPPER_CLOSED)):
        raise ArrayError("gripper commands must be 0 (open) or 1 (closed)")
    out = np.empty((relative.shape[0], ACTION_DIM))
    for k, d in enumerate(relative):
        out[k, :3] = d[:3, 3]
        out[k, 3:6] = se3.matrix_to_rotvec(d[:3, :3])
    out[:, 6] = gripper
    return out


def action_to_transform(row: np.ndarray) -> np.ndarray:
    """Decode one action row (7,) (or its first 6 entries) into its relative transform 4x4."""
    row = np.asarray(row, dtype=float)
    if row.shape not in ((ACTION_DIM,), (ACTION_DIM - 1,)):
        raise ArrayError(f"an action row has shape (7,), got {row.shape}")
    return se3.pose_from_pos_rotvec(row[:3], row[3:6])


def build_place_actions(poses_bar: np.ndarray, cfg: ReversalConfig) -> np.ndarray:
    """All actions of one PvP place episode.

    Args:
        poses_bar: Downsampled retrieval poses (M_bar+1, 4, 4), grasp first, clearance last.
        cfg: Reversal settings (number of release steps).

    Returns:
        Actions (M_bar + N, 7): the reversed trajectory with the gripper closed, then
        ``cfg.release_steps`` identity actions with the gripper open.
    """
    rel = relative_actions(place_poses(poses_bar))
    moves = action_vectors(rel, np.full(rel.shape[0], GRIPPER_CLOSED))
    release = np.zeros((cfg.release_steps, ACTION_DIM))
    release[:, 6] = GRIPPER_OPEN
    return np.concatenate([moves, release], axis=0)


def compose_actions(start_pose: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Roll actions out from a start pose: ``T_{k+1} = T_k @ dT_k``.

    Args:
        start_pose: The pose (4, 4) the first action starts from (the clearance pose).
        actions: Action rows (K, 7).

    Returns:
        Poses (K+1, 4, 4), the start pose first.
    """
    start_pose = _check_poses(np.asarray(start_pose)[None], "start_pose")[0]
    actions = np.asarray(actions, dtype=float)
    if actions.ndim != 2 or actions.shape[1] != ACTION_DIM:
        raise ArrayError(f"actions must have shape (K, 7), got {actions.shape}")
    out = np.empty((actions.shape[0] + 1, 4, 4))
    out[0] = start_pose
    for k, row in enumerate(actions):
        out[k + 1] = out[k] @ action_to_transform(row)
    return out
