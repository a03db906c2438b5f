"""Evaluating a policy over a list of starts, and what the rollouts add up to."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pvp.errors import ConfigError
from pvp.evaluation.env import PlaceEnv
from pvp.evaluation.rollout import EvalStart, RolloutConfig, RolloutRecord
from pvp.evaluation.video import RolloutVideo, video_name
from pvp.outcomes import FailureMode
from pvp.policy.runner import PlacePolicy


@dataclass(frozen=True)
class EvalSummary:
    """What a list of rollouts adds up to.

    Attributes:
        rollouts: Rollouts run.
        successes: Placed in a free valid target by the policy's own release.
        own_target: Successes that went back where their object came from.
        failures: Count per failure mode (every mode listed, zeros included).
        steps_mean: Mean policy steps of the successful rollouts (0 without any).
        steps_std: Their population standard deviation.
    """

    rollouts: int
    successes: int
    own_target: int
    failures: dict[FailureMode, int]
    steps_mean: float
    steps_std: float

    @property
    def success_rate(self) -> float:
        """Successes per rollout (0 without rollouts)."""
        return self.successes / self.rollouts if self.rollouts else 0.0


def summarize_rollouts(records: Sequence[RolloutRecord]) -> EvalSummary:
    """Count successes and failure modes; step statistics of the successes."""
    counts = Counter(r.failure for r in records if not r.success)
    steps = np.array([r.steps for r in records if r.success], dtype=float)
    return EvalSummary(
        rollouts=len(records),
        successes=sum(r.success for r in records),
        own_target=sum(r.success and r.own_target for r in records),
        failures={mode: counts.get(mode, 0) for mode in FailureMode},
        steps_mean=float(steps.mean()) if steps.size else 0.0,
        steps_std=float(steps.std()) if steps.size else 0.0,
    )


def _rolled_out(
    env: PlaceEnv,
    policy: PlacePolicy,
    start: EvalStart,
    on_frame: Callable[[np.ndarray], None] | None,
) -> RolloutRecord:
    """One rollout through the environment: the policy sees the newest frame."""
    obs, _ = env.reset(options={"start": start})
    policy.reset(start.seed)
    while True:
        frame = obs["wrist"][-1]
        if on_frame is not None:
            on_frame(frame)
        obs, _, terminated, truncated, info = env.step(policy.act(frame))
        if terminated or truncated:
            return info["rollout"]


def evaluate(
    policy: PlacePolicy,
    task: str,
    starts: Sequence[EvalStart],
    cfg: RolloutConfig | None = None,
    video_dir: Path | None = None,
    on_rollout: Callable[[RolloutRecord], None] | None = None,
) -> tuple[RolloutRecord, ...]:
    """Roll ``policy`` out from every start, in order, each in the scene it was drawn in,
    through the task's environment (:class:`~pvp.evaluation.env.PlaceEnv`).

    Args:
        policy: The policy (reset with each start's seed).
        task: The task the policy places in; every start must be of it.
        starts: From :func:`pvp.evaluation.starts.make_starts`.
        cfg: Horizon, period, release length.
        video_dir: Write ``rollout_<i>.mp4`` per start here (wrist view and overview), each
            once its rollout has finished.
        on_rollout: Called after each rollout (progress).

    Raises:
        ConfigError: A start was drawn in another task's scene.
    """
    for start in starts:
        if start.scene.task != task:
            raise ConfigError(
                f"start {start.index} was drawn in the {start.scene.task} scene, "
                f"not the {task} task's"
            )
    records = []
    with PlaceEnv(task, kind="rack", rollout=cfg) as env:
        for start in starts:
            if video_dir is None:
                record = _rolled_out(env, policy, start, None)
            else:
                path = Path(video_dir) / video_name(start.index)
                with RolloutVideo(path, env.world_of(start).scene) as video:
                    record = _rolled_out(env, policy, start, video.add)
            records.append(record)
            if on_rollout is not None:
                on_rollout(record)
    return tuple(records)
