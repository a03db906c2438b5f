"""One policy rollout: from a held start, 5 Hz actions until the policy lets go, then judged.

A rollout is a loop over a :class:`~pvp.world.World`: :class:`Rollout` holds the episode
and is stepped from outside, one action at a time, so a policy (:func:`drive`), an
environment wrapper or a person who takes over can act in it. The policy sees only the wrist
camera. Each action is executed by :func:`pvp.sim.actions.apply_action`, exactly as a demo's
action was. The rollout ends when the policy has held the gripper open for as many steps as
the demos' release (the paper's N = 5), when the object is no longer in a closed hand
(dropped, or let go by an opening the policy took back), or when the horizon passes. Only a
released object is judged by the shared placement test, which then backs the hand away and
waits for the object to rest; a policy that never opened the gripper failed, whatever the
placement test would have said.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pvp.actions import gripper_closed
from pvp.errors import ConfigError, PhysicsFailure
from pvp.evaluation.kinds import StartKind, kind_of
from pvp.outcomes import TRUNCATING, FailureMode, failure_mode
from pvp.policy.runner import PlacePolicy
from pvp.sim.config import SceneConfig
from pvp.timing import HORIZON, POLICY_DT, RELEASE_STEPS
from pvp.world import World

logger = logging.getLogger(__name__)

DROP_STEPS = 2  # policy steps without finger contact, gripper closed, that count as a drop


@dataclass(frozen=True)
class RolloutConfig:
    """How a rollout runs.

    Attributes:
        dt: Policy period, seconds (the demos' 0.2 s).
        horizon: Most policy steps before the rollout is cut off.
        release_steps: Consecutive open-gripper steps that end the rollout (the demos' N).
    """

    dt: float = POLICY_DT
    horizon: int = HORIZON
    release_steps: int = RELEASE_STEPS


@dataclass(frozen=True)
class EvalStart:
    """A placing episode's start: an object held at a clearance pose.

    Attributes:
        index: Position in its list of starts.
        seed: The seed the policy is reset with at this start.
        object_name: The held object.
        home: Where it was taken from: its target (``slot_3``, ``coaster``), or ``"table"``
            for a plate picked up from the plate stand.
        state: Full simulator state (``mjSTATE_INTEGRATION``) with the object held.
        target: The controller's TCP target there (4, 4): where the first action starts.
        taken: Targets other objects occupy at the start (a plate put there is not placed).
        scene: The scene it was drawn in; its state means nothing in any other.
        attempts: Pick-ups drawn for it, the last one held (earlier ones failed).
        goal: The object's pose (4, 4) where it stood before the pick-up (where a person
            finishing the place would put it back), if known.
    """

    index: int
    seed: int
    object_name: str
    home: str
    state: np.ndarray
    target: np.ndarray
    taken: tuple[str, ...]
    scene: SceneConfig
    attempts: int = 1
    goal: np.ndarray | None = None

    @property
    def kind(self) -> StartKind:
        """Where the object was picked up: ``"rack"`` (its slot) or ``"table"`` (the stand)."""
        return kind_of(self.scene)


@dataclass(frozen=True)
class RolloutRecord:
    """What one rollout did.

    Attributes:
        index: The start's index.
        seed: The start's seed.
        object_name: The held object.
        home: Where it came from.
        success: Placed in a free valid target, by the policy's own release.
        target: Where it ended up ("" if nowhere valid).
        own_target: Whether that is where it came from.
        steps: Policy steps taken.
        release_step: The first step with the gripper open (-1 if never).
        failure: The failure mode (None on success); a mode's word (or "" for none) is
            taken too, as eval.json and results.json store it.
        reason: The placement test's words, or why the rollout ended.
    """

    index: int
    seed: int
    object_name: str
    home: str
    success: bool
    target: str
    own_target: bool
    steps: int
    release_step: int
    failure: FailureMode | None
    reason: str

    def __post_init__(self) -> None:
        # Statistics count the modes: a record with another word would be counted nowhere.
        object.__setattr__(self, "failure", failure_mode(self.failure))
        if self.success == (self.failure is not None):
            raise ConfigError(
                f"rollout {self.index}: a record names a failure exactly when it failed, "
                f"not success={self.success} with failure {self.failure!r}"
            )


def restore(world: World, start: EvalStart) -> None:
    """Put the world back at a start: state, stiff controller, target.

    Raises:
        ConfigError: The world's scene is not the one the start was drawn in (a rack start's
            state would load into the scene with the plate stand, and mean another scene).
    """
    if world.scene_config != start.scene:
        raise ConfigError(
            f"start {start.index} ({start.kind}, {start.object_name}) was drawn in another "
            "scene; roll it out in build_scene(start.scene)"
        )
    world.reset_to(np.asarray(start.state), np.asarray(start.target))


class Rollout:
    """One placing episode over a world, stepped from outside, one action at a time.

    :meth:`begin` restores the start; each :meth:`step` executes one action and decides
    whether the episode has ended (the release held for ``release_steps``, the object loose in
    a closed hand, the horizon, or a step the physics could not take); :meth:`record` judges
    it, once. Whoever steps it decides the actions: a policy (:func:`run_rollout`), an
    environment's caller (:class:`pvp.evaluation.env.PlaceEnv`), or a person who took over.

    Args:
        world: The world of the start's scene.
        start: Where the episode starts.
        cfg: Horizon, period and release length.
    """

    def __init__(self, world: World, start: EvalStart, cfg: RolloutConfig | None = None):
        self.world, self.start = world, start
        self.cfg = cfg or RolloutConfig()
        self.steps = 0
        self.release_step = -1  # the first step with the gripper open
        self._open_run = 0
        self._loose = 0
        self._ended: FailureMode | None = None  # why it ended before the placement test
        self._reason = ""
        self._done = False
        self._frame: np.ndarray | None = None
        self._record: RolloutRecord | None = None

    def begin(self) -> np.ndarray:
        """Restore the start; the first wrist frame."""
        restore(self.world, self.start)
        self._frame = None
        return self.frame

    @property
    def frame(self) -> np.ndarray:
        """The wrist frame now (rendered once per step, when first asked for)."""
        if self._frame is None:
            self._frame = self.world.wrist_frame()
        return self._frame

    @property
    def done(self) -> bool:
        """Whether the episode has ended: no further step is taken."""
        return self._done

    @property
    def truncated(self) -> bool:
        """Whether it ended at the horizon rather than by the policy's release or a loss."""
        return self._done and self._ended in TRUNCATING

    def step(self, action: np.ndarray) -> None:
        """Execute ``action`` over one period and update the episode's state.

        Raises:
            ConfigError: The episode has already ended.
        """
        if self._done:
            raise ConfigError("the rollout has ended; begin another from a start")
        self._frame = None
        try:
            self.world.act(action, self.cfg.dt)
        except PhysicsFailure as exc:
            logger.warning("rollout from start %d: %s", self.start.index, exc)
            self._end(FailureMode.PHYSICS_FAILURE, reason=str(exc))
            return
        self.steps += 1
        if gripper_closed(action):
            self._after_closed()
        else:
            self._after_open()
        if not self._done and self.steps >= self.cfg.horizon:
            opened = self.release_step >= 0
            self._end(FailureMode.TIMEOUT if opened else FailureMode.GRIPPER_NEVER_OPENED)

    def _after_closed(self) -> None:
        self._open_run = 0
        held = self.world.holds(self.start.object_name)
        self._loose = 0 if held else self._loose + 1
        if self._loose >= DROP_STEPS:  # it fell from a closed hand, or after a brief opening
            opened = self.release_step >= 0
            self._end(FailureMode.EARLY_RELEASE if opened else FailureMode.DROPPED)

    def _after_open(self) -> None:
        if self.release_step < 0:
            self.release_step = self.steps - 1
        self._open_run += 1
        if self._open_run >= self.cfg.release_steps:
            self._done = True  # released as the demos release: the placement test judges

    def _end(self, failure: FailureMode, reason: str = "") -> None:
        self._ended, self._reason, self._done = failure, reason or str(failure), True

    def record(self) -> RolloutRecord:
        """The judged episode (the placement test runs once, on the first call).

        Raises:
            ConfigError: The episode has not ended yet.
        """
        if not self._done:
            raise ConfigError("the rollout has not ended; step it until done")
        if self._record is None:
            self._record = self._judged()
        return self._record

    def _judged(self) -> RolloutRecord:
        """Where the object is, and whether that counts as placed."""
        name = self.start.object_name
        if self._ended is FailureMode.PHYSICS_FAILURE:
            return self._made("", self._ended, self._reason)
        if self._ended is not None:
            where = self.world.where(name).target or ""
            return self._made(where, self._ended, self._reason)
        try:
            result = self.world.judge(name)
        except PhysicsFailure as exc:
            return self._made("", FailureMode.PHYSICS_FAILURE, str(exc))
        target = result.target or ""
        if result.success and target in self.start.taken:
            taken = f"{target} already held another object"
            return self._made(target, FailureMode.SLOT_TAKEN, taken)
        if result.success:
            return self._made(target, None, "")
        return self._made("", result.fault, result.reason)

    def _made(self, target: str, failure: FailureMode | None, reason: str) -> RolloutRecord:
        start = self.start
        return RolloutRecord(
            index=start.index,
            seed=start.seed,
            object_name=start.object_name,
            home=start.home,
            success=failure is None,
            target=target,
            own_target=bool(target) and target == start.home,
            steps=self.steps,
            release_step=self.release_step,
            failure=failure,
            reason=reason,
        )


# Called between steps with the rollout so far and the policy's proposed action; True ends
# the policy's control there, before that action.
StepHook = Callable[[Rollout, np.ndarray], bool]


def drive(
    rollout: Rollout,
    policy: PlacePolicy,
    on_frame: Callable[[np.ndarray], None] | None = None,
    hook: StepHook | None = None,
) -> bool:
    """Step ``rollout`` with ``policy``'s actions from its start until it ends, or until
    ``hook`` takes over; whether it was taken over.

    Args:
        rollout: Not yet begun.
        policy: Reset with the start's seed before the first frame.
        on_frame: Called with every wrist frame the policy sees (videos).
        hook: Shown the rollout and the action the policy proposes, before every step;
            True takes over there (the action is not executed).
    """
    rollout.begin()
    policy.reset(rollout.start.seed)
    while not rollout.done:
        frame = rollout.frame
        if on_frame is not None:
            on_frame(frame)
        action = policy.act(frame)
        if hook is not None and hook(rollout, action):
            return True
        rollout.step(action)
    return False


def run_rollout(
    world: World,
    policy: PlacePolicy,
    start: EvalStart,
    cfg: RolloutConfig | None = None,
    on_frame: Callable[[np.ndarray], None] | None = None,
) -> RolloutRecord:
    """Roll ``policy`` out from ``start`` and judge it.

    Args:
        world: The world of the start's scene.
        policy: Reset with the start's seed before the first frame.
        start: Where the episode starts.
        cfg: Horizon, period and release length.
        on_frame: Called with every wrist frame the policy sees (videos).
    """
    rollout = Rollout(world, start, cfg)
    drive(rollout, policy, on_frame)
    return rollout.record()
