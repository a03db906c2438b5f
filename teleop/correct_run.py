"""A run of corrections: a policy's rollouts from their own starts, corrected and written.

The starts come from the seed tree's correction branch (:meth:`pvp.seeding.SeedTree.starts`),
never the evaluation's, so a policy is never corrected on the starts it is judged on. Start
``i``'s rollout, its policy draws and the corrector's choices depend on the seed and ``i``
alone. Every rollout becomes one episode of the file (source ``correction``): the ones the
policy finished alone too, marked as such.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from pvp.collection.config import CollectionConfig
from pvp.dataset import DatasetMeta, DatasetWriter
from pvp.errors import ConfigError
from pvp.evaluation.rollout import RolloutConfig
from pvp.evaluation.starts import StartSource
from pvp.policy.runner import PlacePolicy
from pvp.seeding import SeedTree
from pvp.sim.config import SceneConfig
from pvp.sim.world import SimWorld
from pvp.tasks import DEFAULT_TASK, task_named
from pvp.timing import POLICY_RATE_HZ
from teleop.correction import (
    CorrectionOutcome,
    SimulatedCorrector,
    TakeoverRules,
    correct_rollout,
)
from teleop.simulated_teacher import SimulatedTeacher

CORRECTORS = ("simulated", "human")


@dataclass(frozen=True)
class CorrectionSettings:
    """What a correction run does.

    Attributes:
        task: The scene (``dishrack``: the corrector places plates in the rack).
        rollouts: Rollouts to run (each becomes an episode).
        seed: The seed of the starts, the policy's draws and the corrector's choices.
        rules: When the simulated corrector takes over.
        rollout: Horizon, period and release length of the policy's part.
        policy: What the policy is (its run folder and weights digest), stored with the data.
        corrector: Who takes over: ``simulated`` (by :attr:`rules`) or ``human`` (a person at
            the browser view; the rules play no part then). The file's teacher.
    """

    task: str = DEFAULT_TASK
    rollouts: int = 16
    seed: int = 0
    rules: TakeoverRules = TakeoverRules()
    rollout: RolloutConfig = RolloutConfig()
    policy: tuple[tuple[str, str], ...] = ()
    corrector: Literal["simulated", "human"] = "simulated"

    def __post_init__(self) -> None:
        if self.corrector not in CORRECTORS:
            raise ConfigError(f"corrector must be one of {CORRECTORS}, got {self.corrector!r}")
        if not task_named(self.task).correctable:
            raise ConfigError(
                f"corrections place plates in the dish rack; the {self.task} task has no "
                "simulated corrector yet"
            )
        if isinstance(self.rollouts, bool) or not isinstance(self.rollouts, int):
            raise ConfigError(f"--rollouts must be a positive integer, got {self.rollouts!r}")
        if self.rollouts < 1:
            raise ConfigError(f"--rollouts must be a positive integer, got {self.rollouts}")
        SeedTree(self.seed)  # refuses a seed out of range

    def meta(self) -> DatasetMeta:
        """The file's metadata: a resume with other settings is refused."""
        config = {
            "task": self.task,
            "seed": self.seed,
            "rate_hz": POLICY_RATE_HZ,
            "scene": CollectionConfig(task=self.task).to_json_dict()["scene"],
            "starts": "correction",
            "rules": dataclasses.asdict(self.rules),
            "rollout": dataclasses.asdict(self.rollout),
            "policy": dict(self.policy),
        }
        if self.corrector == "human":  # a person takes over when they judge it goes wrong
            del config["rules"]
        return DatasetMeta("correction", self.corrector, self.task, False, self.seed, config)


def collect_corrections(
    policy: PlacePolicy,
    writer: DatasetWriter,
    settings: CorrectionSettings,
    on_outcome: Callable[[CorrectionOutcome], None] | None = None,
) -> list[CorrectionOutcome]:
    """Run the rollouts the file does not hold yet, correct them, write each as it ends.

    Args:
        policy: The policy to correct.
        writer: The file (its episodes so far are the run's first rollouts).
        settings: The run.
        on_outcome: Called after each rollout is written (progress).
    """
    if settings.corrector != "simulated":
        raise ConfigError(
            "collect_corrections runs the simulated corrector; a person corrects "
            "through the browser view (pvp-workbench correct)"
        )
    outcomes = []
    streams = SeedTree(settings.seed).starts("correction")
    with (
        StartSource(settings.task, settings.seed, branch="correction") as source,
        SimWorld.build(SceneConfig(task=settings.task)) as world,
    ):
        for index in range(writer.episodes, settings.rollouts):
            start = source.draw(index)
            corrector = SimulatedCorrector(settings.rules)
            teacher = SimulatedTeacher(streams.corrector(index))
            outcome = correct_rollout(world, policy, start, corrector, teacher, settings.rollout)
            writer.add_episode(outcome.episode)
            outcomes.append(outcome)
            if on_outcome is not None:
                on_outcome(outcome)
    return outcomes
