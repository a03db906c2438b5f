"""``eval.json``: one evaluation's settings, every rollout, and their summary."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from pvp.errors import OutputError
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
    """Write ``content`` to ``path`` through a temporary file."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(json.dumps(content, indent=1))
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
