"""The Train tab's work: train one policy per size and seed on a dataset, evaluate each.

Every policy of a sweep faces the same held-out starts (drawn once, as ``pvp-workbench eval``
draws them), so their success rates compare pairwise. Each run folder ends up as
``pvp-workbench train`` and ``pvp-workbench eval`` leave it: checkpoint, ``policy.json``,
``loss.png`` and ``eval.json``; rerunning a sweep resumes its training runs.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass
from pathlib import Path

from pvp.policy.checkpoint import RunSpec
from workbench.tui.jobs import Job

log = logging.getLogger(__name__)

EVAL_FILE = "eval.json"
START_KIND = "rack"


@dataclass(frozen=True)
class SweepSettings:
    """What the Train tab runs.

    Attributes:
        data: The dataset file.
        sizes: Training demos N of each run (nested subsets: the first N placed demos).
        seeds: Seeds per size (0, 1, ...).
        preset: "ci", "cpu" or "paper".
        policy: Action head, "gmm" or "gaussian".
        steps: Gradient steps (None: the preset's).
        rollouts: Evaluation rollouts per policy.
        horizon: Most policy steps per rollout.
        runs: Folder the run folders go in.
        mode: How the mixture picks a mode at low noise.
        start_seed: Seed of the list of evaluation starts.
    """

    data: Path
    sizes: tuple[int, ...]
    seeds: int
    preset: str
    policy: str
    steps: int | None
    rollouts: int
    horizon: int
    runs: Path
    mode: str = "sample"
    start_seed: int = 0


@dataclass(frozen=True)
class PlannedRun:
    """One training run of a sweep and where it goes."""

    spec: RunSpec
    folder: Path


@dataclass(frozen=True)
class SweepRow:
    """One evaluated policy: what it was trained on and how it did.

    Attributes:
        label: What the data was (the dataset file's name).
        demos: Training demos N.
        seed: Training seed.
        steps: Gradient steps trained.
        train_nll: Last training loss.
        successes: Rollouts that placed.
        rollouts: Rollouts run.
        own_target: Successes back in their object's own slot.
        folder: The run folder (its ``eval.json`` holds every rollout).
    """

    label: str
    demos: int
    seed: int
    steps: int
    train_nll: float
    successes: int
    rollouts: int
    own_target: int
    folder: Path

    @property
    def success_rate(self) -> float:
        """Successes per rollout."""
        return self.successes / self.rollouts if self.rollouts else 0.0


@dataclass(frozen=True)
class SweepProgress:
    """Where the sweep is: units of work done of the total, and one line saying what."""

    done: int
    total: int
    text: str


@dataclass(frozen=True)
class RunFinished:
    """A policy was trained and evaluated."""

    row: SweepRow


def plan_sweep(s: SweepSettings) -> tuple[PlannedRun, ...]:
    """One run per size and seed, in that order (bad settings fail here, before any work)."""
    from pvp.policy.config import preset

    chosen = preset(s.preset, s.policy)
    runs = []
    for demos in s.sizes:
        for seed in range(s.seeds):
            train = dataclasses.replace(chosen.train, seed=seed)
            if s.steps is not None:
                train = dataclasses.replace(train, steps=s.steps)
            spec = RunSpec(str(s.data), demos, chosen.name, chosen.network, train)
            name = f"{s.data.stem}-{chosen.name}-{s.policy}-n{demos}-s{seed}"
            runs.append(PlannedRun(spec, s.runs / name))
    return tuple(runs)


def eval_settings(s: SweepSettings):
    """The evaluation every policy of the sweep gets."""
    from pvp.evaluation.report import EvalSettings
    from pvp.evaluation.rollout import RolloutConfig

    return EvalSettings(
        s.rollouts, START_KIND, s.start_seed, s.mode, RolloutConfig(horizon=s.horizon)
    )


def check_run_folders(runs: tuple[PlannedRun, ...], settings) -> None:
    """Refuse, before any work, a run folder whose ``eval.json`` used other settings."""
    from pvp.errors import OutputError
    from pvp.evaluation.report import existing_settings

    for run in runs:
        old = existing_settings(run.folder / EVAL_FILE)
        if old is not None and old != dataclasses.asdict(settings):
            raise OutputError(
                f"{run.folder} holds an evaluation with other settings; choose another runs folder"
            )


class _Counter:
    """Units of work: every training step and every rollout, and the starts once."""

    def __init__(self, job: Job, runs: tuple[PlannedRun, ...], rollouts: int) -> None:
        self.job = job
        self.total = sum(r.spec.train.steps + rollouts for r in runs) + rollouts
        self.base = 0

    def report(self, extra: int, text: str) -> None:
        self.job.report(SweepProgress(self.base + extra, self.total, text))


def run_sweep(job: Job, s: SweepSettings) -> tuple[SweepRow, ...]:
    """Train and evaluate every run of the sweep; cancelling keeps finished runs and the
    last checkpoint of the run in training."""
    runs = plan_sweep(s)
    settings = eval_settings(s)
    check_run_folders(runs, settings)
    count = _Counter(job, runs, s.rollouts)
    starts = None
    rows = []
    for i, run in enumerate(runs):
        where = f"run {i + 1}/{len(runs)} (N={run.spec.demos}, seed {run.spec.train.seed})"
        _train(run, count, where)
        count.base += run.spec.train.steps
        if starts is None:
            starts = _starts(run, s, count)
            count.base += s.rollouts
        row = _evaluate(run, starts, settings, count, where)
        count.base += s.rollouts
        rows.append(row)
        job.report(RunFinished(row))
    return tuple(rows)


def _train(run: PlannedRun, count: _Counter, where: str) -> None:
    from pvp.policy.train import train_policy

    count.report(0, f"{where}: loading demos")

    def on_progress(p) -> None:
        count.report(p.step, f"{where}: step {p.step}/{p.steps}, loss {p.loss:.3f}")

    train_policy(run.spec, run.folder, on_progress=on_progress)


def _starts(run: PlannedRun, s: SweepSettings, count: _Counter):
    from pvp.evaluation.starts import make_starts
    from pvp.policy.checkpoint import read_meta

    task = read_meta(run.folder).dataset.task
    count.report(0, f"drawing {s.rollouts} held-out starts")
    return make_starts(
        task,
        s.rollouts,
        s.start_seed,
        lambda n: count.report(n, f"drawing held-out starts: {n}/{s.rollouts}"),
    )


def _evaluate(run: PlannedRun, starts, settings, count: _Counter, where: str) -> SweepRow:
    from pvp.evaluation.evaluate import evaluate, summarize_rollouts
    from pvp.evaluation.report import eval_json, write_eval_json
    from pvp.policy.runner import LearnedPolicy

    policy, meta = LearnedPolicy.load(run.folder, settings.mode)
    t0 = time.perf_counter()
    placed: list[bool] = []

    def on_rollout(record) -> None:
        placed.append(record.success)
        text = f"{where}: rollout {len(placed)}/{len(starts)}, {sum(placed)} placed"
        count.report(len(placed), text)

    records = evaluate(policy, meta.dataset.task, starts, settings.rollout, None, on_rollout)
    seconds = time.perf_counter() - t0
    write_eval_json(run.folder / EVAL_FILE, eval_json(run.folder, meta, settings, records, seconds))
    summary = summarize_rollouts(records)
    return _row(run.folder, meta, summary.successes, summary.rollouts, summary.own_target)


def _row(folder: Path, meta, successes: int, rollouts: int, own_target: int) -> SweepRow:
    return SweepRow(
        label=Path(meta.spec.data).name,
        demos=meta.spec.demos,
        seed=meta.spec.train.seed,
        steps=meta.step,
        train_nll=meta.train_loss[-1][1] if meta.train_loss else float("nan"),
        successes=successes,
        rollouts=rollouts,
        own_target=own_target,
        folder=folder,
    )


def load_results(runs: Path) -> list[SweepRow]:
    """The evaluated policies already in a runs folder (each run folder's ``eval.json`` and
    ``policy.json``), in folder order; folders that are not evaluated runs are skipped."""
    import json

    from pvp.errors import PvpError
    from pvp.policy.checkpoint import read_meta

    rows = []
    for report in sorted(Path(runs).glob(f"*/{EVAL_FILE}")):
        try:
            summary = json.loads(report.read_text())["summary"]
            meta = read_meta(report.parent)
            rows.append(
                _row(
                    report.parent,
                    meta,
                    int(summary["successes"]),
                    int(summary["rollouts"]),
                    int(summary["own_target"]),
                )
            )
        except (OSError, ValueError, KeyError, TypeError, PvpError) as exc:
            log.info("results: %s left out (%s)", report.parent, exc)
    return rows
