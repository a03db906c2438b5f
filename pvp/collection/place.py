"""Placing by reversing: the pose log -> place actions -> a rollout that records the demo.

The rollout starts at the commanded clearance pose and applies each action as a relative
target, ``T_{k+1} = T_k @ dT_k``, interpolated over one policy period (0.2 s), exactly as a
policy's actions will be executed. Per step it records the wrist frame (128x128 RGB, stacked
4 deep at load time), the full simulator state, the TCP pose, the finger opening and the
commanded target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvp import se3
from pvp.noise import augment_poses
from pvp.reversal import build_place_actions, downsample_nearest
from pvp.sim.controller import STIFF
from pvp.world import World

from .config import CollectionConfig
from .start import PoseLog

PLACE_STIFFNESS = STIFF  # the reversed poses must be followed: a swinging plate misses the slot


def place_actions(log: PoseLog, cfg: CollectionConfig, rng: np.random.Generator) -> np.ndarray:
    """Downsample the log (dt), optionally perturb the leading place poses, build actions."""
    _, poses_bar = downsample_nearest(log.times, log.poses, cfg.reversal.dt)
    if cfg.noise:
        # augment_poses works on place order (clearance first): reverse, perturb, reverse back.
        place = augment_poses(poses_bar[::-1], rng, cfg.noise_config)
        poses_bar = place[::-1].copy()
    return build_place_actions(poses_bar, cfg.reversal)


@dataclass(frozen=True)
class Rollout:
    """What a place rollout recorded, one row per action.

    Attributes:
        frames: (T, H, W, 3) uint8 wrist frames, each taken before its action.
        states: (T, S) full simulator states before each action.
        ee_pose: (T, 7) measured TCP pose before each action.
        gripper: (T, 1) finger opening (m) before each action.
        target_pose: (T, 7) commanded TCP target before each action.
    """

    frames: np.ndarray
    states: np.ndarray
    ee_pose: np.ndarray
    gripper: np.ndarray
    target_pose: np.ndarray


def execute_actions(
    world: World, actions: np.ndarray, dt: float, with_frames: bool = False
) -> Rollout:
    """Roll action rows out from the controller's current target, recording each step.

    Args:
        world: The running world; its target is the start pose (the clearance pose).
        actions: (T, 7) rows ``[dx, dy, dz, rx, ry, rz, gripper]``.
        dt: Seconds per action.
        with_frames: Record the wrist camera's frames (replays need none).
    """
    frames, states, ee, grip, targets = [], [], [], [], []
    for row in np.asarray(actions, dtype=float):
        if with_frames:
            frames.append(world.wrist_frame())
        states.append(world.state())
        ee.append(se3.pose_vector(world.tcp_pose()))
        grip.append([world.finger_opening()])
        targets.append(se3.pose_vector(world.target_pose()))
        world.act(row, dt)
    empty = np.zeros((0, 1, 1, 3), dtype=np.uint8)
    return Rollout(
        np.asarray(frames, dtype=np.uint8) if frames else empty,
        np.asarray(states),
        np.asarray(ee),
        np.asarray(grip, dtype=float),
        np.asarray(targets),
    )
