"""One run of a study, in a worker: train one policy, evaluate it on the study's starts.

The run folder holds the checkpoint (an interrupted run resumes from it) and, once the
evaluation is done, ``result.json``: the run's record for results.json plus its timings. A
folder whose ``result.json`` carries the run's key is a finished run and is not run again. A
checkpoint that cannot be resumed (damaged, or another run's) is moved aside to
``policy.broken`` (``policy.broken-2``...) and the run trained afresh, so a rerun of the
study goes on.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pvp.errors import CheckpointError, DatasetError, OutputError
from pvp.evaluation.evaluate import evaluate, summarize_rollouts
from pvp.evaluation.report import policy_description, summary_json
from pvp.evaluation.starts import load_starts
from pvp.policy.checkpoint import CheckpointMeta, RunSpec, load_network
from pvp.policy.runner import LearnedPolicy
from pvp.policy.train import TrainResult, pinned_torch, train_policy

from .plan import RunConfig
from .starts import starts_digest

RESULT_FILE = "result.json"
POLICY_FOLDER = "policy"

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunResult:
    """A finished run.

    Attributes:
        key: The run's key.
        record: Its entry in results.json (depends only on the config).
        train_seconds: Training wall time.
        eval_seconds: Evaluation wall time.
    """

    key: str
    record: dict[str, Any]
    train_seconds: float
    eval_seconds: float


def read_result(folder: Path) -> RunResult | None:
    """The finished run in ``folder``, whatever its key; None if it has no readable result."""
    path = Path(folder) / RESULT_FILE
    try:
        data = json.loads(path.read_text())
        return RunResult(data["key"], data["record"], data["train_seconds"], data["eval_seconds"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def cached_result(folder: Path, key: str) -> RunResult | None:
    """The finished run in ``folder`` if its key is ``key``, else None."""
    result = read_result(folder)
    return result if result is not None and result.key == key else None


_IN_CONFIG = ("dataset", "data", "demos_sha256")  # paths, and what the config already says


def _record(cfg: RunConfig, meta: CheckpointMeta, records) -> dict[str, Any]:
    policy = {k: v for k, v in policy_description(meta).items() if k not in _IN_CONFIG}
    (part,) = meta.data  # a study's run trains on one dataset
    return {
        "key": cfg.key,
        "config": cfg.to_json(),
        "policy": policy,
        "train_demos": list(part.selection.train),
        "val_demos": list(part.selection.val),
        "train_loss": [list(p) for p in meta.train_loss],
        "val_loss": [list(p) for p in meta.val_loss],
        "versions": meta.versions,
        "rollouts": [dataclasses.asdict(r) for r in records],
        "summary": summary_json(summarize_rollouts(records)),
    }


def train_afresh_if_broken(spec: RunSpec, folder: Path) -> TrainResult:
    """Train (or resume) ``spec`` in ``folder``; one whose checkpoint cannot be resumed is
    moved aside (nothing is deleted) and the run trained from the start."""
    try:
        return train_policy(spec, folder)
    except CheckpointError as exc:
        aside = folder.with_name(f"{folder.name}.broken")
        n = 1
        while aside.exists():
            n += 1
            aside = folder.with_name(f"{folder.name}.broken-{n}")
        folder.rename(aside)
        log.warning(
            "%s cannot be resumed (%s); moved it to %s, training afresh", folder, exc, aside
        )
        return train_policy(spec, folder)


def _write_result(folder: Path, result: RunResult) -> None:
    content = {
        "key": result.key,
        "record": result.record,
        "train_seconds": result.train_seconds,
        "eval_seconds": result.eval_seconds,
    }
    tmp = folder / f".{RESULT_FILE}.tmp"
    try:
        tmp.write_text(json.dumps(content, indent=1))
        tmp.replace(folder / RESULT_FILE)
    except OSError as exc:  # a full disk: the checkpoint stays, a rerun evaluates it again
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write {folder / RESULT_FILE}: {exc.strerror or exc}") from None


def run_policy(cfg: RunConfig) -> RunResult:
    """Train and evaluate one policy; write and return its result.

    Torch is pinned once, for training and evaluation together; the policy is evaluated
    with the metadata training returned (its weights checked against it).

    Raises:
        DatasetError: The demos or the starts file are not the ones the run was planned on.
        OutputError: The run folder cannot be written.
    """
    folder = Path(cfg.folder)
    with pinned_torch(cfg.train.threads):
        t0 = time.perf_counter()
        trained = train_afresh_if_broken(cfg.spec, folder / POLICY_FOLDER)
        t1 = time.perf_counter()
        starts = load_starts(Path(cfg.starts))
        if starts_digest(starts) != cfg.starts_sha256:
            raise DatasetError(f"{cfg.starts} is not the list of starts this run was planned on")
        meta = trained.meta
        net = load_network(trained.folder, meta)
        policy = LearnedPolicy(net, meta.stats, cfg.mode, cfg.chunking)  # type: ignore[arg-type]
        records = evaluate(policy, cfg.task, starts, cfg.rollout)
        t2 = time.perf_counter()
    result = RunResult(cfg.key, _record(cfg, meta, records), t1 - t0, t2 - t1)
    _write_result(folder, result)
    return result
