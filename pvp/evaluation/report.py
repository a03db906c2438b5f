"""``eval.json``: one evaluation's settings, every rollout, and their summary.

The file is an :class:`EvalReport`, written by :func:`write_eval` and read back by
:func:`read_eval`, here and nowhere else; a file of another format is refused in one line.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from pvp.atomic import read_json, write_text_atomic
from pvp.errors import ConfigError, DatasetError
from pvp.evaluation.evaluate import EvalSummary, summarize_rollouts
from pvp.evaluation.rollout import RolloutConfig, RolloutRecord
from pvp.policy.checkpoint import CheckpointMeta, package_versions
from pvp.policy.config import ChunkExecution

FORMAT = "pvp-workbench-eval/2"


@dataclasses.dataclass(frozen=True)
class EvalSettings:
    """What an evaluation was asked to do.

    Attributes:
        rollouts: Starts evaluated.
        start: Where the object is picked up (``"rack"``: its slot; ``"table"``: the plate
            stand beside the rack).
        seed: Seed of the list of starts.
        mode: How the mixture picks a mode at low noise.
        rollout: Horizon, period and release length.
        chunking: How a chunked policy's predictions become actions.
        scene: ``"data"``: drawn and rolled out in the scene the policy's data was recorded
            in; ``"default"``: in the task's default scene.
    """

    rollouts: int
    start: str
    seed: int
    mode: str
    rollout: RolloutConfig
    chunking: ChunkExecution = dataclasses.field(default_factory=ChunkExecution)
    scene: str = "data"


def policy_description(meta: CheckpointMeta) -> dict[str, Any]:
    """What the evaluated policy is, from its ``policy.json``: ``source`` joins the sources of
    its files (``pvp+correction``); ``data`` lists each file's path, count and digest."""
    first = meta.data[0]
    sources = dict.fromkeys(part.source for part in meta.data)
    return {
        "preset": meta.spec.preset,
        "policy": meta.spec.network.head,
        "chunk": meta.spec.network.chunk,
        "demos": meta.train_demos,
        "steps": meta.step,
        "seed": meta.spec.train.seed,
        "source": "+".join(sources),
        "teacher": first.teacher,
        "task": meta.task,
        "noise_augmented": first.noise_augmented,
        "segment": meta.spec.segment,
        "dataset": first.path,
        "data": [{k: part.to_json()[k] for k in ("path", "demos", "sha256")} for part in meta.data],
        "demos_sha256": meta.spec.demos_sha256,
    }


def summary_json(summary: EvalSummary) -> dict[str, Any]:
    """A summary as plain JSON data, its success rate included."""
    return {**dataclasses.asdict(summary), "success_rate": summary.success_rate}


def rollout_json(record: RolloutRecord) -> dict[str, Any]:
    """A rollout record as plain JSON data (eval.json's and results.json's layout).

    A success stores its failure as "", as files have always held it.
    """
    return {**dataclasses.asdict(record), "failure": str(record.failure or "")}


def rollout_from_json(data: dict[str, Any]) -> RolloutRecord:
    """Inverse of :func:`rollout_json`.

    Raises:
        DatasetError: A field is missing or unknown (a record of another schema).
    """
    names = [f.name for f in dataclasses.fields(RolloutRecord)]
    if not isinstance(data, dict) or sorted(data) != sorted(names):
        found = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise DatasetError(f"a rollout record must hold {names}, not {found}")
    try:
        return RolloutRecord(**data)
    except ConfigError as e:
        raise DatasetError(f"{e} (a record of another schema)") from None


@dataclasses.dataclass(frozen=True)
class EvalReport:
    """The contents of ``eval.json`` (format :data:`FORMAT`).

    Attributes:
        checkpoint: The run folder evaluated (absolute).
        policy: What the policy is (:func:`policy_description`).
        settings: What the evaluation was asked to do.
        rollouts: Every rollout, in start order.
        seconds: Wall time of the evaluation.
        versions: Package versions.
    """

    checkpoint: str
    policy: dict[str, Any]
    settings: EvalSettings
    rollouts: tuple[RolloutRecord, ...]
    seconds: float
    versions: dict[str, str] = dataclasses.field(default_factory=package_versions)

    @property
    def summary(self) -> EvalSummary:
        """What the rollouts add up to."""
        return summarize_rollouts(self.rollouts)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data, the format tag first and the summary with it."""
        return {
            "format": FORMAT,
            "checkpoint": self.checkpoint,
            "policy": self.policy,
            "settings": dataclasses.asdict(self.settings),
            "rollouts": [rollout_json(r) for r in self.rollouts],
            "summary": summary_json(self.summary),
            "seconds": self.seconds,
            "versions": self.versions,
        }

    @staticmethod
    def from_json(data: dict[str, Any], where: str = "eval.json") -> EvalReport:
        """Inverse of :meth:`to_json`.

        Raises:
            DatasetError: Another format, or a damaged record (one line).
        """
        found = data.get("format") if isinstance(data, dict) else None
        if found != FORMAT:
            raise DatasetError(
                f"{where} is an evaluation of format {found}; this version reads {FORMAT}"
            )
        try:
            s = data["settings"]
            settings = EvalSettings(
                int(s["rollouts"]),
                str(s["start"]),
                int(s["seed"]),
                str(s["mode"]),
                RolloutConfig(**s["rollout"]),
                ChunkExecution(**s["chunking"]),
                str(s["scene"]),
            )
            rollouts = tuple(rollout_from_json(r) for r in data["rollouts"])
            return EvalReport(
                str(data["checkpoint"]),
                dict(data["policy"]),
                settings,
                rollouts,
                float(data["seconds"]),
                dict(data["versions"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"{where} is damaged ({type(exc).__name__}: {exc})") from None


def eval_report(
    checkpoint: Path,
    meta: CheckpointMeta,
    settings: EvalSettings,
    records: tuple[RolloutRecord, ...],
    seconds: float,
) -> EvalReport:
    """The evaluation of the policy in ``checkpoint`` (what ``eval.json`` holds)."""
    return EvalReport(
        str(Path(checkpoint).resolve()), policy_description(meta), settings, records, seconds
    )


def write_eval(path: Path, report: EvalReport) -> None:
    """Write ``report`` to ``path`` (:meth:`EvalReport.to_json`), whole or not at all."""
    write_text_atomic(path, json.dumps(report.to_json(), indent=1))


def read_eval(path: Path) -> EvalReport:
    """The evaluation in ``path``.

    Raises:
        DatasetError: Unreadable, not JSON, of another format or damaged (one line).
    """
    data = read_json(path, "is not an evaluation")
    return EvalReport.from_json(data, str(path))


def holds_other_evaluation(path: Path, settings: EvalSettings) -> bool:
    """Whether ``path`` holds an evaluation made with other settings than ``settings``, or a
    file that is no evaluation this version reads (neither is overwritten)."""
    if not Path(path).exists():
        return False
    try:
        return read_eval(path).settings != settings
    except DatasetError:
        return True
