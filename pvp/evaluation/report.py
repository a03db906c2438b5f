"""``eval.json``: one evaluation's settings, every rollout, and their summary."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from pvp.atomic import write_text_atomic
from pvp.evaluation.evaluate import EvalSummary, summarize_rollouts
from pvp.evaluation.rollout import RolloutConfig, RolloutRecord
from pvp.policy.checkpoint import CheckpointMeta, package_versions
from pvp.policy.config import ChunkExecution

FORMAT = "pvp-workbench-eval/1"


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
    """

    rollouts: int
    start: str
    seed: int
    mode: str
    rollout: RolloutConfig
    chunking: ChunkExecution = dataclasses.field(default_factory=ChunkExecution)


def policy_description(meta: CheckpointMeta) -> dict[str, Any]:
    """What the evaluated policy is, from its ``policy.json``."""
    ds = meta.dataset
    return {
        "preset": meta.spec.preset,
        "policy": meta.spec.network.head,
        "chunk": meta.spec.network.chunk,
        "demos": len(ds.selection.train),
        "steps": meta.step,
        "seed": meta.spec.train.seed,
        "source": ds.source,
        "teacher": ds.teacher,
        "task": ds.task,
        "noise_augmented": ds.noise_augmented,
        "dataset": ds.path,
        "dataset_sha256": ds.sha256,
    }


def summary_json(summary: EvalSummary) -> dict[str, Any]:
    """A summary as plain JSON data, its success rate included."""
    return {**dataclasses.asdict(summary), "success_rate": summary.success_rate}


def eval_json(
    checkpoint: Path,
    meta: CheckpointMeta,
    settings: EvalSettings,
    records: tuple[RolloutRecord, ...],
    seconds: float,
) -> dict[str, Any]:
    """The contents of ``eval.json``."""
    return {
        "format": FORMAT,
        "checkpoint": str(Path(checkpoint).resolve()),
        "policy": policy_description(meta),
        "settings": dataclasses.asdict(settings),
        "rollouts": [dataclasses.asdict(r) for r in records],
        "summary": summary_json(summarize_rollouts(records)),
        "seconds": seconds,
        "versions": package_versions(),
    }


def existing_settings(path: Path) -> dict[str, Any] | None:
    """The settings of an ``eval.json`` already at ``path`` (None if there is none)."""
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())["settings"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def write_eval_json(path: Path, content: dict[str, Any]) -> None:
    """Write ``content`` to ``path`` whole or not at all."""
    write_text_atomic(path, json.dumps(content, indent=1))
