"""The corrections study's runs: PvP plus k simulated corrections against k more PvP demos.

Per training seed: the PvP arm trains on the first N demos and on the first N + k (the
study's two sizes); the simulated corrector then runs k rollouts of the N-demo policy from
the seed tree's correction branch (never the evaluation's starts) into
``<out>/data/corrections-<base run>.hdf5``; the corrected arm trains on the N demos plus that
file's usable episodes (the corrector's steps alone with segment ``expert``) and sits in the
report's N + k cell, paired with the N + k PvP policy of its seed on the same starts.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from pvp.dataset import DatasetWriter, open_dataset
from pvp.evaluation.rollout import RolloutConfig
from pvp.executor import Executor
from pvp.policy.checkpoint import RunSpec
from pvp.policy.runner import LearnedPolicy
from pvp.policy.sources import DataPart
from pvp.policy.train import demos_digest, pinned_torch
from teleop.correct_run import CorrectionSettings, collect_corrections

from .data import DATA_FOLDER
from .plan import RunConfig, plan_runs
from .results import CorrectedRollout, CorrectionFile
from .runs import POLICY_FOLDER, RunResult
from .settings import CORRECTED_ARM, StudySettings

# Runs a list of configs, reusing finished ones: (results by key, how many were reused).
RunAll = Callable[[list[RunConfig]], tuple[dict[str, RunResult], int]]


@dataclass(frozen=True)
class CorrectJob:
    """One correction run, in a worker: k rollouts of a base policy, corrected and written.

    Attributes:
        base: The base run (its folder holds the policy).
        path: The correction file.
        rollouts: Correction rollouts k.
        seed: Seed of the correction starts and the corrector's choices.
        segment: Which steps of a correction the corrected run trains on.
    """

    base: RunConfig
    path: str
    rollouts: int
    seed: int
    segment: str


def correction_settings(job: CorrectJob, weights_sha256: str) -> CorrectionSettings:
    """The correction run of ``job`` on the policy whose weights have that digest."""
    policy = (("run", Path(job.base.folder).name), ("weights_sha256", weights_sha256))
    return CorrectionSettings(
        task=job.base.task,
        rollouts=job.rollouts,
        seed=job.seed,
        rollout=RolloutConfig(horizon=job.base.rollout.horizon),
        policy=policy,
    )


def run_correct_job(job: CorrectJob) -> CorrectionFile:
    """Correct the rollouts the file does not hold yet (a rerun continues it); what it holds."""
    base = job.base
    with pinned_torch(base.train.threads):
        folder = Path(base.folder) / POLICY_FOLDER
        policy, meta = LearnedPolicy.load(folder, base.mode, base.chunking)  # type: ignore[arg-type]
        settings = correction_settings(job, meta.weights_sha256)
        with DatasetWriter(Path(job.path), settings.meta(), resume=True) as writer:
            collect_corrections(policy, writer, settings)
    return read_corrections(Path(job.path), base, job.segment)


def read_corrections(path: Path, base: RunConfig, segment: str) -> CorrectionFile:
    """What a correction file holds, and how many of its episodes train with ``segment``
    (placed ones; with ``expert``, only those a corrector took over)."""
    reader = open_dataset(path)
    rollouts = []
    for i in reader.indices:
        attrs = reader.episode(i).attrs
        rollouts.append(
            CorrectedRollout(
                int(attrs["start_index"]),
                str(attrs["object"]),
                int(attrs["takeover_step"]),
                str(attrs["trigger"]),
                bool(attrs["placed"]),
            )
        )
    usable = sum(r.placed and (segment == "all" or r.takeover_step >= 0) for r in rollouts)
    return CorrectionFile(base.seed, base.key, path.name, tuple(rollouts), usable)


def corrected_run(
    base: RunConfig,
    corrections: CorrectionFile,
    path: Path,
    size: int,
    segment: str,
    digest: Callable[[RunSpec], str] = demos_digest,
) -> RunConfig:
    """The corrected arm's run of ``base``'s seed: its demos plus the usable corrections (the
    base's demos alone if none is), in the report's cell of ``size``; ``digest`` gives the
    ``demos_sha256`` of its demos (:func:`pvp.policy.train.demos_digest`)."""
    parts = base.spec.data
    if corrections.usable:
        parts = (*parts, DataPart(str(path), corrections.usable))
    spec = RunSpec(parts, base.spec.preset, base.network, base.train, segment=segment)
    spec = dataclasses.replace(spec, demos_sha256=digest(spec))
    run = dataclasses.replace(base, arm=CORRECTED_ARM, spec=spec, size=size, folder="")
    return dataclasses.replace(run, folder=str(Path(base.folder).with_name(run.name)))


def correct_jobs(
    bases: Sequence[RunConfig], out: Path, settings: StudySettings
) -> list[CorrectJob]:
    """One correction run per base policy, each into a file named after its run."""
    return [
        CorrectJob(
            base,
            str(Path(out) / DATA_FOLDER / f"corrections-{Path(base.folder).name}.hdf5"),
            settings.corrections,
            settings.seed,
            settings.segment,
        )
        for base in bases
    ]


def run_corrections_study(
    settings: StudySettings,
    out: Path,
    placed: Callable[[list[RunConfig]], list[RunConfig]],
    starts_sha256: str,
    files: dict[str, str],
    executor: Executor,
    run_all: RunAll,
    on_corrected: Callable[[CorrectionFile], None] | None = None,
) -> tuple[list[RunConfig], dict[str, RunResult], int, list[CorrectionFile]]:
    """Every run of the study and its correction files (see the module docstring).

    Args:
        settings: The study.
        out: Its folder.
        placed: Gives planned runs their starts file and folders.
        starts_sha256: Digest of the study's starts.
        files: The dataset's file, by label.
        executor: Runs the training runs and the correction runs.
        run_all: Runs training runs, reusing finished ones.
        on_corrected: Hears of each finished correction file.
    """
    pvp_only = dataclasses.replace(settings, arms=settings.arms[:1])
    configs = placed(list(plan_runs(pvp_only, starts_sha256, files, demos_digest)))
    finished, cached = run_all(configs)
    small, large = settings.sizes
    bases = [cfg for cfg in configs if cfg.demos == small]
    jobs = correct_jobs(bases, out, settings)
    done = dict(_heard(executor.run(run_correct_job, jobs), on_corrected))  # any order
    files_made = [done[i] for i in range(len(jobs))]
    corrected = [
        corrected_run(base, made, Path(job.path), large, settings.segment)
        for base, made, job in zip(bases, files_made, jobs, strict=True)
    ]
    more, more_cached = run_all(corrected)
    return configs + corrected, finished | more, cached + more_cached, files_made


def _heard(
    results: Iterator[tuple[int, CorrectionFile]], hook: Callable[[CorrectionFile], None] | None
) -> Iterator[tuple[int, CorrectionFile]]:
    for index, made in results:
        if hook is not None:
            hook(made)
        yield index, made
