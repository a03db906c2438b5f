"""One run of a study, in a worker: train one policy, evaluate it on the study's starts.

The run folder holds the checkpoint (an interrupted run resumes from it) and, once the
evaluation is done, ``result.json``: the run's record for results.json plus its timings. A
folder whose ``result.json`` carries the run's key is a finished run and is not run again. A
checkpoint that cannot be resumed (damaged, or another run's) is moved aside to
``policy.broken`` (``policy.broken-2``...) and the run trained afresh, so a rerun of the
study goes on.
"""

from __future__ import annotations

import copy
import json
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pvp.atomic import write_text_atomic
from pvp.errors import CheckpointError, DatasetError
from pvp.evaluation.evaluate import evaluate, summarize_rollouts
from pvp.evaluation.report import (
    policy_description,
    rollout_from_json,
    rollout_json,
    summary_json,
)
from pvp.evaluation.rollout import RolloutRecord
from pvp.evaluation.starts import load_starts
from pvp.policy.checkpoint import CheckpointMeta, RunSpec, load_network
from pvp.policy.runner import LearnedPolicy
from pvp.policy.train import TrainResult, pinned_torch, train_policy

from .plan import RunConfig
from .starts import starts_digest

RESULT_FILE = "result.json"
POLICY_FOLDER = "policy"

log = logging.getLogger(__name__)


RECORD_FORMAT = "pvp-workbench-run-record/1"


@dataclass(frozen=True)
class ConfigRecord:
    """A run's config as results.json holds it (:meth:`RunConfig.to_json`): what the report
    and the tables read of it, typed, and the whole config, written back as it was read.

    Attributes:
        arm: The arm's label.
        dataset: The dataset's label.
        demos: The run's size in the report (:attr:`RunConfig.demos`).
        seed: Training seed.
        head: The policy's head (``gmm``, ``gaussian``...).
        steps: Training steps.
        chunk: Actions per prediction (1 where the config names none).
        chunking: How chunks become actions, ``ensemble`` (where the config names none) or
            ``receding``.
        recorded: Every field of the config, as written.
    """

    arm: str
    dataset: str
    demos: int
    seed: int
    head: str
    steps: int
    chunk: int
    chunking: str
    recorded: Mapping[str, Any] = field(repr=False)

    def to_json(self) -> dict[str, Any]:
        """The config as it was recorded (a copy)."""
        return copy.deepcopy(dict(self.recorded))

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> ConfigRecord:
        """The record of a config's JSON (:meth:`RunConfig.to_json`).

        Raises:
            AttributeError, KeyError, TypeError, ValueError: A field is missing or of the
                wrong kind (:meth:`RunRecord.from_json` says so in one line).
        """
        spec = data["spec"]
        network = spec["network"]
        return ConfigRecord(
            arm=str(data["arm"]),
            dataset=str(data["dataset"]),
            demos=int(data["demos"]),
            seed=int(data["seed"]),
            head=str(network["head"]),
            steps=int(spec["train"]["steps"]),
            chunk=int(network.get("chunk", 1)),
            chunking=str(data.get("chunking", {}).get("kind", "ensemble")),
            recorded=copy.deepcopy(dict(data)),
        )


@dataclass(frozen=True)
class RunRecord:
    """A finished run's entry in results.json (depends only on its config).

    Attributes:
        key: The run's key.
        config: The run's config.
        policy: What the policy is (:func:`~pvp.evaluation.report.policy_description`, less
            the paths and what the config says).
        train_demos: Its training demos, by index in the file.
        val_demos: Its validation demos.
        train_loss: (step, mean training loss) pairs.
        val_loss: (step, validation loss) pairs.
        versions: Package versions of the training.
        rollouts: Every rollout, in start order.
    """

    key: str
    config: ConfigRecord
    policy: dict[str, Any]
    train_demos: tuple[int, ...]
    val_demos: tuple[int, ...]
    train_loss: tuple[tuple[int, float], ...]
    val_loss: tuple[tuple[int, float], ...]
    versions: dict[str, str]
    rollouts: tuple[RolloutRecord, ...]

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data, as results.json lists it (with the rollouts' summary)."""
        return {
            "format": RECORD_FORMAT,
            "key": self.key,
            "config": self.config.to_json(),
            "policy": self.policy,
            "train_demos": list(self.train_demos),
            "val_demos": list(self.val_demos),
            "train_loss": [list(p) for p in self.train_loss],
            "val_loss": [list(p) for p in self.val_loss],
            "versions": self.versions,
            "rollouts": [rollout_json(r) for r in self.rollouts],
            "summary": summary_json(summarize_rollouts(self.rollouts)),
        }

    @staticmethod
    def from_json(data: dict[str, Any]) -> RunRecord:
        """Inverse of :meth:`to_json`.

        Raises:
            DatasetError: A record of another format, or a damaged one (one line).
        """
        found = data.get("format") if isinstance(data, dict) else None
        if found != RECORD_FORMAT:
            raise DatasetError(
                f"a run record of format {found}; this version reads {RECORD_FORMAT}"
            )
        try:
            return RunRecord(
                str(data["key"]),
                ConfigRecord.from_json(data["config"]),
                dict(data["policy"]),
                tuple(int(i) for i in data["train_demos"]),
                tuple(int(i) for i in data["val_demos"]),
                tuple((int(s), float(v)) for s, v in data["train_loss"]),
                tuple((int(s), float(v)) for s, v in data["val_loss"]),
                dict(data["versions"]),
                tuple(rollout_from_json(r) for r in data["rollouts"]),
            )
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"a damaged run record ({type(exc).__name__}: {exc})") from None


@dataclass(frozen=True)
class RunResult:
    """A finished run.

    Attributes:
        key: The run's key.
        record: Its entry in results.json.
        train_seconds: Training wall time.
        eval_seconds: Evaluation wall time.
    """

    key: str
    record: RunRecord
    train_seconds: float
    eval_seconds: float


def read_result(folder: Path) -> RunResult | None:
    """The finished run in ``folder``, whatever its key; None if it has no result this
    version reads (the run is then done again; one of another format says so in a line)."""
    path = Path(folder) / RESULT_FILE
    try:
        data = json.loads(path.read_text())
        record = RunRecord.from_json(data["record"])
        return RunResult(data["key"], record, data["train_seconds"], data["eval_seconds"])
    except DatasetError as exc:
        log.warning("%s: %s; the run is done again", path, exc)
        return None
    except (OSError, ValueError, KeyError, TypeError):
        return None


def cached_result(folder: Path, key: str) -> RunResult | None:
    """The finished run in ``folder`` if its key is ``key``, else None."""
    result = read_result(folder)
    return result if result is not None and result.key == key else None


_IN_CONFIG = ("dataset", "data", "demos_sha256")  # paths, and what the config already says


def _record(cfg: RunConfig, meta: CheckpointMeta, records) -> RunRecord:
    policy = {k: v for k, v in policy_description(meta).items() if k not in _IN_CONFIG}
    part, *more = meta.data  # the study's dataset, then any correction files
    if more:  # what each file gave, without its path (the key hashes none)
        policy["parts"] = [
            {
                "source": p.source,
                "demos": p.demos,
                "sha256": p.sha256,
                "train": list(p.selection.train),
            }
            for p in meta.data
        ]
    return RunRecord(
        cfg.key,
        ConfigRecord.from_json(cfg.to_json()),
        policy,
        part.selection.train,
        part.selection.val,
        meta.train_loss,
        meta.val_loss,
        meta.versions,
        tuple(records),
    )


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
        "record": result.record.to_json(),
        "train_seconds": result.train_seconds,
        "eval_seconds": result.eval_seconds,
    }
    # A full disk raises OutputError: the checkpoint stays, a rerun evaluates it again.
    write_text_atomic(folder / RESULT_FILE, json.dumps(content, indent=1))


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
