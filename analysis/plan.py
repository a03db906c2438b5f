"""The runs of a study: one per arm, size and training seed, each named by its config's hash.

A run trains one policy and evaluates it on the study's starts. Its :class:`RunConfig` holds
everything its result depends on: the training run's :class:`~pvp.policy.checkpoint.RunSpec`
(network and training settings from the preset, the seed, the digest of the demos it trains
and validates on), the content digest of the starts, the rollout settings. Its key hashes no
path, so it does not change when the output folder moves, and a finished run whose key
matches is not run again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from pvp.evaluation.rollout import RolloutConfig
from pvp.policy.checkpoint import RunSpec
from pvp.policy.config import ChunkExecution, NetworkConfig, TrainConfig, to_json_dict
from pvp.policy.sources import DataPart

from .settings import StudySettings

RUN_FORMAT = "pvp-workbench-run/2"


@dataclass(frozen=True)
class RunConfig:
    """One policy of a study: what it trains on, how, and how it is evaluated. The study
    plans it, the worker runs it, and its :class:`RunSpec` is the checkpoint's own.

    Attributes:
        arm: The arm's label.
        dataset: The dataset's label.
        spec: The training run: the dataset file and its first N placed demos, the preset's
            network (with the arm's head) and training settings (with this seed), and the
            planned ``demos_sha256`` of the demos it reads (training and validation).
        task: The scene of the evaluation.
        starts_sha256: Digest of the evaluation starts.
        rollout: Horizon, period and release length of each rollout.
        mode: How a mixture picks its mode at low noise.
        chunking: How a chunked policy's predictions become actions.
        size: The size of the report's cell the run belongs to, where it is not the demos it
            trains on (the corrected arm's N + k; 0: the spec's demos).
        starts: The starts file (where, not what: not part of the key).
        folder: The run folder (not part of the key).
    """

    arm: str
    dataset: str
    spec: RunSpec
    task: str
    starts_sha256: str
    rollout: RolloutConfig
    mode: str
    chunking: ChunkExecution = ChunkExecution()
    size: int = 0
    starts: str = ""
    folder: str = ""

    @property
    def demos(self) -> int:
        """The run's size in the report: its training demos N, or :attr:`size` if set."""
        return self.size or self.spec.demos

    @property
    def seed(self) -> int:
        """Training seed."""
        return self.spec.train.seed

    @property
    def network(self) -> NetworkConfig:
        """The policy's network."""
        return self.spec.network

    @property
    def train(self) -> TrainConfig:
        """The training settings."""
        return self.spec.train

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data without paths (``demos`` and ``seed`` repeated from the spec for
        the report's readers)."""
        return {
            "arm": self.arm,
            "dataset": self.dataset,
            "demos": self.demos,
            "seed": self.seed,
            "spec": self.spec.to_json(paths=False),
            "task": self.task,
            "starts_sha256": self.starts_sha256,
            "rollout": to_json_dict(self.rollout),
            "mode": self.mode,
            "chunking": to_json_dict(self.chunking),
        }

    @property
    def key(self) -> str:
        """sha256 of the format tag and the canonical JSON of the config."""
        text = json.dumps({"format": RUN_FORMAT, "config": self.to_json()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def name(self) -> str:
        """A readable folder name: arm, size, seed and the key's first digits."""
        arm = self.arm.replace(" ", "-")
        return f"{arm}-n{self.demos}-s{self.seed}-{self.key[:10]}"


def plan_runs(
    settings: StudySettings,
    starts_sha256: str,
    files: Mapping[str, str],
    digest: Callable[[RunSpec], str],
) -> tuple[RunConfig, ...]:
    """Every run of the study, in report order: arm, then size, then seed.

    Args:
        settings: The study.
        starts_sha256: Digest of the study's starts.
        files: Each dataset's file, by label (what the runs read; not part of their keys).
        digest: The ``demos_sha256`` of a spec's demos
            (:func:`pvp.policy.train.demos_digest`), asked once per dataset and size.
    """
    rollout = RolloutConfig(horizon=settings.horizon)
    digests: dict[tuple[str, int], str] = {}
    runs = []
    for arm in settings.arms:
        chosen = settings.presets[arm.head]
        network = chosen.network
        if settings.chunk:
            network = dataclasses.replace(network, chunk=settings.chunk)
        for size in settings.sizes:
            for seed in range(settings.seeds):
                spec = RunSpec(
                    data=(DataPart(files[arm.dataset], size),),
                    preset=chosen.name,
                    network=network,
                    train=dataclasses.replace(chosen.train, seed=seed),
                )
                if (arm.dataset, size) not in digests:  # the same demos for every seed
                    digests[(arm.dataset, size)] = digest(spec)
                known = digests[(arm.dataset, size)]
                runs.append(
                    RunConfig(
                        arm=arm.label,
                        dataset=arm.dataset,
                        spec=dataclasses.replace(spec, demos_sha256=known),
                        task=settings.task,
                        starts_sha256=starts_sha256,
                        rollout=rollout,
                        mode=settings.mode,
                        chunking=ChunkExecution(component=settings.component),
                    )
                )
    return tuple(runs)


def val_demos(settings: StudySettings) -> int:
    """Validation demos each run holds out after its training demos (the preset's)."""
    return settings.training.val_demos


def demos_needed(settings: StudySettings) -> int:
    """Placed demos a collected dataset must hold: the largest size plus its validation demos,
    so every run's validation demos are the same whichever sizes share the sweep."""
    return max(settings.sizes) + val_demos(settings)
