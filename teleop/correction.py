"""Corrections on a policy's rollouts: watch it, take over when it goes wrong, finish the place.

HG-DAgger's recipe for behaviour cloning. A rollout runs as ``eval`` runs it
(:func:`pvp.evaluation.rollout.drive`); a corrector watches every step through the rollout's
hook. When it takes over, the policy's proposed action is not executed: the simulated teacher
(:meth:`teleop.simulated_teacher.SimulatedTeacher.finish`) guides the arm from where it is
through a teaching session, as a person at the browser would, and the placement test judges
the result. The episode keeps both parts, marked step by step (``obs/expert``), so training
can use the corrector's part alone or all of it; a rollout the policy finished alone is kept
too, marked all policy, so the file says how often the policy needed help.

The simulated corrector steps in on rules a person watching would also follow
(:class:`TakeoverRules`): the gripper about to open while the plate is not down between the
tines of a free slot; the plate tilted past what the placement test accepts; no progress
toward the slot for some steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pvp.actions import gripper_closed
from pvp.dataset import AttrValue, EpisodeData
from pvp.errors import ConfigError
from pvp.evaluation.rollout import EvalStart, Rollout, RolloutConfig, StepHook, drive
from pvp.placement import PLATE_MAX_TILT_DEG, PlacementResult
from pvp.policy.runner import PlacePolicy
from pvp.reversal import GRIPPER_CLOSED, GRIPPER_OPEN
from pvp.se3 import pose_vector
from pvp.sim.placement import plate_tilt_deg, slot_between_tines
from pvp.sim.world import SimWorld
from pvp.world import World
from teleop.session import Recording, TeachingSession, recording_to_episode
from teleop.simulated_teacher import SimulatedTeacher

TRIGGERS = ("release out of place", "tilted", "no progress")


@dataclass(frozen=True)
class TakeoverRules:
    """When the simulated corrector takes over.

    Attributes:
        max_tilt_deg: The plate leans further than the placement test accepts: it cannot be
            placed like that.
        stall_steps: Steps (at 5 Hz) in which the plate came no closer to where it stood.
        progress_m: How much closer counts as progress.
    """

    max_tilt_deg: float = PLATE_MAX_TILT_DEG
    stall_steps: int = 15  # 3 s: longer than any pause in the demos' placing motion
    progress_m: float = 0.01

    def __post_init__(self) -> None:
        if self.stall_steps < 1 or self.progress_m <= 0 or not 0 < self.max_tilt_deg <= 90:
            raise ConfigError(f"takeover rules out of range: {self}")


@dataclass(frozen=True)
class _Held:
    """What the teacher needs of the start: the plate and where it stood."""

    object_name: str
    object_goal: np.ndarray


@dataclass
class _Watch:
    """What the corrector has seen of one rollout."""

    best: float = np.inf  # the plate's closest distance to its goal so far
    since_best: int = 0  # steps since it last came ``progress_m`` closer
    trigger: str = ""


class SimulatedCorrector:
    """Watches a rollout step by step (:meth:`watch` is its hook) and takes over by rule.

    Args:
        rules: When to take over.
    """

    def __init__(self, rules: TakeoverRules | None = None) -> None:
        self.rules = rules or TakeoverRules()
        self._watch = _Watch()

    def reset(self) -> None:
        """Forget the last rollout."""
        self._watch = _Watch()

    @property
    def trigger(self) -> str:
        """Why it took over in this rollout ("" while it has not)."""
        return self._watch.trigger

    def watch(self, rollout: Rollout, action: np.ndarray) -> bool:
        """Whether to take over before ``action`` (the policy's next) is executed."""
        world = rollout.world
        assert isinstance(world, SimWorld)
        scene, start = world.scene, rollout.start
        name = start.object_name
        if plate_tilt_deg(scene, name) > self.rules.max_tilt_deg:
            return self._take("tilted")
        if world.gripper_closed() and not gripper_closed(action):
            slot = slot_between_tines(scene, name)
            if slot is None or slot in start.taken:
                return self._take("release out of place")
        away = scene.object_pose(name)[:3, 3] - goal_of(start)[:3, 3]
        return self._stalled(float(np.linalg.norm(away)))

    def _stalled(self, distance: float) -> bool:
        w = self._watch
        if distance < w.best - self.rules.progress_m or w.best == np.inf:
            w.best, w.since_best = distance, 0
            return False
        w.since_best += 1
        return self._take("no progress") if w.since_best >= self.rules.stall_steps else False

    def _take(self, trigger: str) -> bool:
        self._watch.trigger = trigger
        return True


def goal_of(start: EvalStart) -> np.ndarray:
    if start.goal is None:
        raise ConfigError(
            f"start {start.index} does not say where {start.object_name} stood; draw "
            "corrections' starts with pvp.evaluation.starts.StartSource"
        )
    return np.asarray(start.goal)


@dataclass
class PolicySteps:
    """The policy's part of an episode, one row per executed step."""

    frames: list[np.ndarray] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)
    gripper: list[float] = field(default_factory=list)
    fingers: list[float] = field(default_factory=list)
    states: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)

    def log(self, world: World, frame: np.ndarray, action: np.ndarray) -> None:
        self.frames.append(frame)
        self.poses.append(pose_vector(world.tcp_pose()))
        self.gripper.append(GRIPPER_CLOSED if world.gripper_closed() else GRIPPER_OPEN)
        self.fingers.append(world.finger_opening())
        self.states.append(world.state())
        self.actions.append(np.asarray(action, dtype=np.float64))

    def episode(self, attrs: dict[str, AttrValue]) -> EpisodeData:
        t = len(self.actions)
        obs = {
            "wrist_rgb": np.asarray(self.frames, dtype=np.uint8),
            "ee_pose": np.asarray(self.poses),
            "gripper": np.asarray(self.gripper)[:, None],
            "finger_opening": np.asarray(self.fingers)[:, None],
            "expert": np.zeros((t, 1), dtype=bool),
        }
        return EpisodeData(np.asarray(self.actions), np.asarray(self.states), obs, attrs)


@dataclass(frozen=True)
class CorrectionOutcome:
    """One corrected (or uncorrected) rollout.

    Attributes:
        index: The start's index.
        object_name: The held object.
        takeover_step: The step the corrector took over at (-1: the policy acted alone).
        trigger: The rule that fired ("" without a takeover).
        placed: Whether the object ended placed (by the policy's release, or the corrector's).
        target: Where it was placed ("" if nowhere).
        steps: The episode's steps, both parts.
        reason: The placement test's words, or the rollout's failure mode.
        episode: The episode to store.
    """

    index: int
    object_name: str
    takeover_step: int
    trigger: str
    placed: bool
    target: str
    steps: int
    reason: str
    episode: EpisodeData = field(repr=False, compare=False)


def correct_rollout(
    world: SimWorld,
    policy: PlacePolicy,
    start: EvalStart,
    corrector: SimulatedCorrector,
    teacher: SimulatedTeacher,
    cfg: RolloutConfig | None = None,
) -> CorrectionOutcome:
    """Roll ``policy`` out from ``start`` under ``corrector``'s watch, ``teacher`` finishing
    the place when it takes over."""
    corrector.reset()
    rollout, steps, taken = watch_policy(world, policy, start, corrector.watch, cfg)
    if not taken:
        return outcome_alone(start, rollout, steps)
    return _finished_by(world, start, rollout.steps, corrector.trigger, steps, teacher)


def watch_policy(
    world: SimWorld,
    policy: PlacePolicy,
    start: EvalStart,
    takes_over: StepHook,
    cfg: RolloutConfig | None = None,
) -> tuple[Rollout, PolicySteps, bool]:
    """Drive ``policy`` from ``start`` until it ends or ``takes_over`` says so, logging every
    step it executes; the rollout, its steps, and whether it was taken over.

    Args:
        world: The world of the start's scene.
        policy: The policy to watch.
        start: Where the rollout starts (it must say where its object stood).
        takes_over: Asked before every step with the rollout and the proposed action; True
            takes over there (the action is not executed, nor logged).
        cfg: Horizon, period and release length.
    """
    goal_of(start)
    rollout, steps = Rollout(world, start, cfg), PolicySteps()

    def hook(r: Rollout, action: np.ndarray) -> bool:
        if takes_over(r, action):
            return True
        steps.log(world, r.frame, action)
        return False

    return rollout, steps, drive(rollout, policy, hook=hook)


def outcome_alone(start: EvalStart, rollout: Rollout, steps: PolicySteps) -> CorrectionOutcome:
    """A rollout the policy finished without a takeover, judged as ``eval`` judges it."""
    record = rollout.record()
    attrs = _attrs(start, -1, "", record.success, record.target)
    return CorrectionOutcome(
        start.index,
        start.object_name,
        -1,
        "",
        record.success,
        record.target,
        record.steps,
        str(record.failure or ""),
        steps.episode(attrs),
    )


def _finished_by(
    world: SimWorld,
    start: EvalStart,
    at: int,
    trigger: str,
    steps: PolicySteps,
    teacher: SimulatedTeacher,
) -> CorrectionOutcome:
    """The simulated teacher's part from step ``at``, judged, joined to the policy's part."""
    held = _Held(start.object_name, goal_of(start))
    session = TeachingSession(world)
    try:
        recording = teacher.finish(session, held)
        result: PlacementResult = world.judge(start.object_name)
    finally:
        session.release_arm()  # the arm's posture back to the one rollouts start with
        session.close()
    return outcome_corrected(start, at, trigger, steps, recording, result)


def outcome_corrected(
    start: EvalStart,
    at: int,
    trigger: str,
    steps: PolicySteps,
    recording: Recording,
    result: PlacementResult,
) -> CorrectionOutcome:
    """A rollout taken over at step ``at``: the policy's steps, then the corrector's recording,
    in one episode marked step by step, placed if ``result`` found the object in a free target.

    Args:
        start: Where the rollout started.
        at: The policy steps executed before the takeover.
        trigger: Why the corrector took over.
        steps: The policy's part.
        recording: The corrector's part, from the takeover on.
        result: The placement judgement where the correction ended.
    """
    free = result.success and result.target not in start.taken
    target = (result.target or "") if free else ""
    placed = bool(target)
    attrs = _attrs(start, at, trigger, placed, target)
    expert = recording_to_episode(recording, attrs)
    episode = _joined(steps.episode(attrs), expert, attrs) if at else _marked(expert, attrs)
    reason = "" if placed else (result.reason or f"{result.target} already held another object")
    return CorrectionOutcome(
        start.index,
        start.object_name,
        at,
        trigger,
        placed,
        target,
        episode.num_samples,
        reason,
        episode,
    )


def _marked(expert: EpisodeData, attrs: dict[str, AttrValue]) -> EpisodeData:
    obs = dict(expert.obs)
    obs["expert"] = np.ones((expert.num_samples, 1), dtype=bool)
    return EpisodeData(expert.actions, expert.states, obs, attrs)


def _joined(policy: EpisodeData, expert: EpisodeData, attrs: dict[str, AttrValue]) -> EpisodeData:
    """The policy's steps, then the corrector's, in one episode."""
    expert = _marked(expert, attrs)
    obs = {k: np.concatenate([policy.obs[k], expert.obs[k]]) for k in policy.obs}
    actions = np.concatenate([policy.actions, expert.actions])
    return EpisodeData(actions, np.concatenate([policy.states, expert.states]), obs, attrs)


def _attrs(
    start: EvalStart, at: int, trigger: str, placed: bool, target: str
) -> dict[str, AttrValue]:
    return {
        "plate": start.object_name,
        "object": start.object_name,
        "slot": start.home,
        "start_index": start.index,
        "takeover_step": at,
        "trigger": trigger,
        "placed": placed,
        "placed_in": target,
    }
