"""The placing task as a Gymnasium environment, judged exactly as ``eval`` judges.

``PlaceEnv`` wraps :class:`~pvp.evaluation.rollout.Rollout`: an episode starts where an
evaluation start holds its object, each step executes one relative action at the data's rate,
and the episode ends as a rollout ends. ``eval`` rolls its policies out through this class, so
a policy from outside the workbench meets the same starts and the same judge.

- Observation: ``wrist`` the last ``frames`` wrist frames (frames, 128, 128, 3) uint8, oldest
  first, the first frame repeated until that many have been seen (as the training loader
  stacks them); ``tcp_pose`` (7,) position and quaternion (w, x, y, z); ``gripper`` (1,) the
  gripper command in force (1 closed, 0 open).
- Action: (7,) ``[dx, dy, dz, rx, ry, rz, gripper]`` as in the dataset; the gripper closes for
  a command of at least one half. The space's bounds are generous limits for samplers: an
  action is executed as given.
- Reward: 1 at the last step when the placement test passes, else 0.
- ``terminated`` when the policy's release (or a loss of the object) ended the episode,
  ``truncated`` at the horizon; ``info["rollout"]`` holds the judged
  :class:`~pvp.evaluation.rollout.RolloutRecord` at the last step.
- ``reset(seed=S)`` starts the list of ``eval --seed S`` at its start 0; each ``reset()``
  without a seed takes the next start of the current list (seed 0 until one is given), so a
  run of N episodes meets the starts of ``eval --seed S --rollouts N``, in order. ``options``
  ``{"start": EvalStart}`` starts from a given start instead.
"""

from __future__ import annotations

from collections import deque
from contextlib import ExitStack
from typing import Any

import gymnasium as gym
import numpy as np

from pvp.dataset import IMAGE_SHAPE
from pvp.errors import ConfigError
from pvp.evaluation.kinds import check_kind
from pvp.evaluation.rollout import EvalStart, Rollout, RolloutConfig
from pvp.evaluation.starts import StartSource
from pvp.reversal import ACTION_DIM, GRIPPER_CLOSED, GRIPPER_OPEN
from pvp.se3 import pose_vector
from pvp.sim.config import SceneConfig
from pvp.sim.world import SimWorld
from pvp.tasks import DEFAULT_TASK

FRAMES = 4  # the policies' frame stack
WORKSPACE_M = 3.0  # the TCP stays far inside a cube this far from the world origin
MAX_STEP_M = 0.5  # action bounds: far beyond any 0.2 s step of the data
MAX_STEP_RAD = np.pi
_POSE_BOUND = np.array([WORKSPACE_M] * 3 + [1.0] * 4)  # position, then a unit quaternion


def observation_space(frames: int = FRAMES) -> gym.spaces.Dict:
    """The observation: wrist frames, TCP pose, gripper command."""
    return gym.spaces.Dict(
        {
            "wrist": gym.spaces.Box(0, 255, (frames, *IMAGE_SHAPE), np.uint8),
            "tcp_pose": gym.spaces.Box(-_POSE_BOUND, _POSE_BOUND, dtype=np.float64),
            "gripper": gym.spaces.Box(GRIPPER_OPEN, GRIPPER_CLOSED, (1,), np.float64),
        }
    )


def action_space() -> gym.spaces.Box:
    """The 7-D relative action with generous bounds."""
    high = np.array([MAX_STEP_M] * 3 + [MAX_STEP_RAD] * 3 + [GRIPPER_CLOSED])
    low = np.concatenate([-high[:6], [GRIPPER_OPEN]])
    assert low.size == ACTION_DIM
    return gym.spaces.Box(low, high, dtype=np.float64)


class _Worlds:
    """One simulated world per scene the starts were drawn in, built when first needed."""

    def __init__(self) -> None:
        self._stack = ExitStack()
        self._built: dict[SceneConfig, SimWorld] = {}

    def of(self, scene: SceneConfig) -> SimWorld:
        if scene not in self._built:
            self._built[scene] = self._stack.enter_context(SimWorld.build(scene))
        return self._built[scene]

    def close(self) -> None:
        self._stack.close()
        self._built.clear()


class PlaceEnv(gym.Env):
    """Placing from an evaluation start, one relative action per step (see the module).

    Args:
        task: ``"dishrack"`` or ``"table"``.
        kind: Where the starts pick their object up: ``"rack"`` or ``"table"`` (dishrack).
        query: The objects the starts hold (the task's default when empty).
        rollout: Horizon, period and release length.
        frames: Wrist frames per observation.
        render_mode: ``"rgb_array"`` (the wrist frame now) or None.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(
        self,
        task: str = DEFAULT_TASK,
        kind: str = "rack",
        query: str = "",
        rollout: RolloutConfig | None = None,
        frames: int = FRAMES,
        render_mode: str | None = None,
    ) -> None:
        check_kind(task, kind)
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        self.task, self.kind, self.query = task, kind, query
        self.rollout_config = rollout or RolloutConfig()
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.rollout_config.dt)}
        self.render_mode = render_mode
        self.observation_space = observation_space(frames)
        self.action_space = action_space()
        self._frames: deque[np.ndarray] = deque(maxlen=frames)
        self._worlds = _Worlds()
        self._source: StartSource | None = None
        self._list_seed, self._next_index = 0, 0
        self._drawn: dict[tuple[int, int], EvalStart] = {}
        self.rollout: Rollout | None = None

    def world_of(self, start: EvalStart) -> SimWorld:
        """The world a start rolls out in (built when first needed)."""
        return self._worlds.of(start.scene)

    @property
    def world(self) -> SimWorld:
        """The world of the current episode (after :meth:`reset`)."""
        if self.rollout is None:
            raise ConfigError("reset the environment first")
        return self.rollout.world  # type: ignore[return-value]

    def _start(self, seed: int | None) -> EvalStart:
        """The next start of the list, or start 0 of a newly seeded one."""
        if seed is not None:
            if self._source is not None and seed != self._list_seed:
                self._source.close()
                self._source = None
            self._list_seed, self._next_index = int(seed), 0
        key = (self._list_seed, self._next_index)
        if key not in self._drawn:
            if self._source is None:
                self._source = StartSource(self.task, self._list_seed, self.query, self.kind)
            self._drawn[key] = self._source.draw(self._next_index)
        self._next_index += 1
        return self._drawn[key]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        start = (options or {}).get("start")
        if start is None:
            start = self._start(seed)
        elif start.scene.task != self.task:
            raise ConfigError(
                f"start {start.index} was drawn in the {start.scene.task} scene, "
                f"not the {self.task} task's"
            )
        self.rollout = Rollout(self.world_of(start), start, self.rollout_config)
        frame = self.rollout.begin()
        self._frames.clear()
        self._frames.extend([frame] * self._frames.maxlen)
        info = {"start": start.index, "object": start.object_name, "policy_seed": start.seed}
        return self._observation(), info

    def step(self, action):
        if self.rollout is None:
            raise ConfigError("reset the environment first")
        self.rollout.step(np.asarray(action, dtype=np.float64))
        info: dict[str, Any] = {}
        reward = 0.0
        if self.rollout.done:
            record = self.rollout.record()
            info["rollout"] = record
            reward = 1.0 if record.success else 0.0
        self._frames.append(self.rollout.frame)
        truncated = self.rollout.truncated
        terminated = self.rollout.done and not truncated
        return self._observation(), reward, terminated, truncated, info

    def _observation(self) -> dict[str, np.ndarray]:
        world = self.world
        closed = world.gripper_closed()
        return {
            "wrist": np.stack(self._frames),
            "tcp_pose": pose_vector(world.tcp_pose()),
            "gripper": np.array([GRIPPER_CLOSED if closed else GRIPPER_OPEN]),
        }

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self.rollout is None:
            return None
        return self.rollout.frame

    def close(self) -> None:
        if self._source is not None:
            self._source.close()
            self._source = None
        self._worlds.close()
        super().close()

    def __enter__(self) -> PlaceEnv:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
