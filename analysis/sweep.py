"""A study from settings to report: collect, draw starts, train and evaluate, write.

:func:`check_study` refuses bad input before anything is written; :func:`run_study` then

1. records the settings in ``<out>/study.json`` (a later run with other settings than its
   ``seeds`` is refused);
2. extends each collected dataset to the demos the study needs (one executor job each);
3. draws the starts once, in this process, into ``<out>/starts.npz``;
4. plans one run per arm, size and seed, reuses every run whose ``result.json`` carries its
   key, and sends the rest to the executor;
5. writes ``results.json`` (every record; the same bytes for the same settings and seeds on
   the CPU, whatever the executor), ``timing.json``, ``report.md`` and the charts.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pvp.atomic import write_bytes_atomic
from pvp.dataset import open_dataset
from pvp.errors import ConfigError, OutputError
from pvp.evaluation.rollout import EvalStart
from pvp.executor import Executor
from pvp.policy.checkpoint import package_versions
from pvp.policy.train import demos_digest

from . import plots, stats
from .data import (
    CollectJob,
    check_given,
    collected_path,
    dataset_path,
    dataset_record,
    run_collection,
)
from .plan import RunConfig, demos_needed, plan_runs
from .report import report_markdown
from .results import (
    RESULTS_FILE,
    CorrectionFile,
    DatasetRecord,
    StartsRecord,
    StudyResults,
    results_bytes,
)
from .runs import RESULT_FILE, RunRecord, RunResult, cached_result, read_result, run_policy
from .settings import StudySettings
from .starts import STARTS_FILE, starts_digest, study_starts
from .timing import TIMING_FILE, StudySeconds, StudyTiming, timing_bytes

SETTINGS_FILE = "study.json"
REPORT_FILE = "report.md"
RUNS_FOLDER = "runs"
_OUTPUTS = (SETTINGS_FILE, RESULTS_FILE, REPORT_FILE, STARTS_FILE)

ProgressHook = Callable[[str, int, int], None]  # (what is running, units done, units in all)
RunHook = Callable[[RunRecord], None]  # a finished run's record, as results.json lists it


@dataclass(frozen=True)
class StudyOutcome:
    """What :func:`run_study` produced.

    Attributes:
        results: The contents of results.json.
        timing: The contents of timing.json.
        files: The files written into the output folder.
    """

    results: StudyResults
    timing: StudyTiming
    files: tuple[str, ...]


def check_study(settings: StudySettings, out: Path) -> None:
    """Refuse, writing nothing, an output folder of another study or an unusable given file.

    Raises:
        OutputError: ``out`` holds a report made with other settings.
        DatasetError: A given file is of the wrong source or task, or too small.
        ConfigError: A dataset to collect would hold more demos than a collection makes.
    """
    out = Path(out)
    stored = out / SETTINGS_FILE
    if stored.exists():
        try:
            same = _same_but_seeds(json.loads(stored.read_text()), settings.to_json())
        except (OSError, ValueError):
            same = False
        if not same:
            raise OutputError(
                f"--out {out} holds a report made with other settings; pass another --out "
                "(or repeat that report's command to continue it; only --seeds may change)"
            )
    elif any((out / name).exists() for name in _OUTPUTS):
        raise OutputError(f"--out {out} holds a report of unknown settings; pass another --out")
    for spec in settings.datasets:
        if spec.given is not None:
            check_given(spec, settings.task, max(settings.sizes))
    _check_collectable(settings)


def _same_but_seeds(stored: Any, wanted: dict[str, Any]) -> bool:
    """Whether a stored study asked for the same as ``wanted`` but perhaps its seeds: a run's
    folder is named by its own config, so another seed count reuses every run both share."""
    if not isinstance(stored, dict):
        return False
    return {**stored, "seeds": None} == {**wanted, "seeds": None}


def _check_collectable(settings: StudySettings) -> None:
    """Refuse sizes whose collection would fail in a worker, after the study had started."""
    from pvp.collection.run import MAX_EPISODES

    needed, largest = demos_needed(settings), max(settings.sizes)
    if needed > MAX_EPISODES and any(spec.given is None for spec in settings.datasets):
        held_out = needed - largest
        raise ConfigError(
            f"the largest size, {largest}, and the {held_out} validation demos each run holds "
            f"out need {needed} collected demos, more than a collection holds "
            f"({MAX_EPISODES}); choose sizes of at most {MAX_EPISODES - held_out}"
        )


class _Tracker:
    """Units of work done so far, forwarded to the caller's progress hook."""

    def __init__(self, total: int, hook: ProgressHook | None) -> None:
        self.total, self.done, self.hook = total, 0, hook

    def tell(self, what: str, done: int | None = None) -> None:
        self.done = self.done if done is None else done
        if self.hook is not None:
            self.hook(what, self.done, self.total)


def study_units(settings: StudySettings) -> int:
    """Training runs (and correction runs) of a study: one per arm, size and seed; the
    corrections study's corrected arm has only the larger size, and a correction run per seed."""
    if settings.study == "corrections":
        return settings.seeds * (len(settings.sizes) + 2)
    return len(settings.arms) * len(settings.sizes) * settings.seeds


def _collect(settings: StudySettings, out: Path, executor: Executor, track: _Tracker) -> float:
    needed = demos_needed(settings)
    jobs = [
        CollectJob(
            spec.label,
            spec.source,
            spec.noise,
            str(collected_path(out, spec)),
            needed,
            settings.seed,
            settings.task,
        )
        for spec in settings.datasets
        if spec.given is None
    ]
    seconds = 0.0
    track.tell(f"collecting {', '.join(j.label for j in jobs)}" if jobs else "collected")
    for _, result in executor.run(run_collection, jobs):
        seconds += result.seconds
        track.tell(f"collected {result.label} ({result.episodes} demos)", track.done + 1)
    return seconds


def _datasets(
    settings: StudySettings, out: Path
) -> tuple[tuple[DatasetRecord, ...], dict[str, str]]:
    """Each dataset's record for results.json, and its file by label."""
    records, files = [], {}
    for spec in settings.datasets:
        path = dataset_path(out, spec)
        reader = open_dataset(path)
        file = spec.given if spec.given is not None else str(path.relative_to(out))
        records.append(
            DatasetRecord.from_json(dataset_record(reader, spec, file, max(settings.sizes)))
        )
        files[spec.label] = str(path)
    return tuple(records), files


def _starts_record(starts: Sequence[EvalStart], seed: int) -> StartsRecord:
    """What results.json says of the study's starts, drawn with ``seed``."""
    return StartsRecord(
        STARTS_FILE,
        starts_digest(starts),
        len(starts),
        seed,
        tuple(s.object_name for s in starts),
        tuple(s.home for s in starts),
    )


def _run_all(
    configs: list[RunConfig], executor: Executor, track: _Tracker, on_run: RunHook | None
) -> tuple[dict[str, RunResult], int]:
    done: dict[str, RunResult] = {}
    todo = []
    for cfg in configs:
        cached = cached_result(Path(cfg.folder), cfg.key)
        if cached is not None:
            done[cached.key] = cached
            if on_run is not None:
                on_run(cached.record)
        else:
            todo.append(cfg)
    track.tell(f"runs ({len(done)} reused)", track.done + len(done))
    for index, result in executor.run(run_policy, todo):
        done[result.key] = result
        if on_run is not None:
            on_run(result.record)
        cfg = todo[index]
        track.tell(f"trained {cfg.arm} on {cfg.demos} (seed {cfg.seed})", track.done + 1)
    return done, len(configs) - len(todo)


def run_study(
    settings: StudySettings,
    out: Path,
    executor: Executor,
    on_progress: ProgressHook | None = None,
    executor_name: str = "a local process pool",
    on_run: RunHook | None = None,
) -> StudyOutcome:
    """Run the study into ``out`` (see the module docstring); call :func:`check_study` first.

    ``on_progress`` hears of every unit of work done, ``on_run`` gets each run's record as
    it finishes (reused runs first); an exception raised in either stops the study there,
    leaving what finished.
    """
    t0 = time.perf_counter()
    out = Path(out)
    (out / RUNS_FOLDER).mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(out / SETTINGS_FILE, json.dumps(settings.to_json(), indent=1).encode())
    collecting = sum(spec.given is None for spec in settings.datasets)
    runs_total = study_units(settings)
    track = _Tracker(collecting + settings.rollouts + runs_total, on_progress)

    collect_seconds = _collect(settings, out, executor, track)
    t1 = time.perf_counter()
    base = track.done
    starts_path, starts = study_starts(
        out,
        settings.task,
        settings.rollouts,
        settings.seed,
        lambda n: track.tell("drawing starts", base + n),
    )
    t2 = time.perf_counter()
    records, files = _datasets(settings, out)
    configs, finished, cached, made = _train_and_evaluate(
        settings, out, (starts_path, starts), files, executor, track, on_run
    )
    t3 = time.perf_counter()
    results = StudyResults(
        settings,
        _starts_record(starts, settings.seed),
        records,
        tuple(finished[cfg.key].record for cfg in configs),
        tuple(made),
        package_versions(),
    )
    run_results = [finished[cfg.key] for cfg in configs]
    seconds = StudySeconds(
        collection=t1 - t0,
        collection_worker=collect_seconds,
        starts=t2 - t1,
        runs=t3 - t2,
        training=sum(r.train_seconds for r in run_results),
        evaluation=sum(r.eval_seconds for r in run_results),
        total=time.perf_counter() - t0,
    )
    timing = StudyTiming(executor_name, executor.workers, len(configs), cached, seconds)
    files = _write_outputs(out, results, timing)
    return StudyOutcome(results, timing, files)


def _train_and_evaluate(
    settings: StudySettings,
    out: Path,
    drawn: tuple[Path, tuple[EvalStart, ...]],
    files: dict[str, str],
    executor: Executor,
    track: _Tracker,
    on_run: RunHook | None,
) -> tuple[list[RunConfig], dict[str, RunResult], int, list[CorrectionFile]]:
    """The study's runs (reused where finished): their configs, results by key, how many
    were reused, and the corrections files a corrections study made."""
    starts_path, starts = drawn

    def placed(planned: list[RunConfig]) -> list[RunConfig]:
        folder = out / RUNS_FOLDER
        return [
            dataclasses.replace(cfg, starts=str(starts_path), folder=str(folder / cfg.name))
            for cfg in planned
        ]

    def run_all(configs: list[RunConfig]) -> tuple[dict[str, RunResult], int]:
        return _run_all(configs, executor, track, on_run)

    if settings.study != "corrections":
        configs = placed(list(plan_runs(settings, starts_digest(starts), files, demos_digest)))
        finished, cached = run_all(configs)
        return configs, finished, cached, []
    from .corrections import run_corrections_study

    def on_corrected(made) -> None:
        track.tell(f"corrected seed {made.seed}'s policy", track.done + 1)

    return run_corrections_study(
        settings, out, placed, starts_digest(starts), files, executor, run_all, on_corrected
    )


def study_charts(results: StudyResults) -> dict[str, bytes]:
    """The study's charts as PNG bytes, by file name: the demo lengths, and the success
    rates against size (compare, sizes) or per arm (noise; corrections, per arm and size)."""
    cells = stats.cells(results.runs)
    arms = [a.label for a in results.settings.arms]
    lengths = {d.label: d.lengths for d in results.datasets}
    title = f"{results.settings.preset} preset"
    charts = {"lengths.png": plots.length_histograms(lengths, f"Demo lengths, {title}")}
    if results.study == "corrections":
        named = [dataclasses.replace(c, arm=f"{c.arm}, {c.demos}") for c in cells]
        charts["corrections.png"] = plots.success_bars(named, f"Success, {title}")
    elif results.study in ("compare", "sizes"):
        chart = plots.success_vs_size(cells, arms, f"Success by dataset size, {title}")
        charts["success_vs_size.png"] = chart
    else:
        n = results.settings.sizes[0]
        charts["noise.png"] = plots.success_bars(cells, f"Success on {n} demos, {title}")
    return charts


def _write_outputs(out: Path, results: StudyResults, timing: StudyTiming) -> tuple[str, ...]:
    files = {
        RESULTS_FILE: results_bytes(results),
        TIMING_FILE: timing_bytes(timing),
        REPORT_FILE: report_markdown(results, timing).encode(),
        **study_charts(results),
    }
    for name, content in files.items():
        write_bytes_atomic(out / name, content)
    return tuple(files)


def finished_runs(out: Path) -> int:
    """Runs with a result in ``out`` (what an interrupted study keeps)."""
    return sum(1 for _ in (Path(out) / RUNS_FOLDER).glob(f"*/{RESULT_FILE}"))


def finished_records(out: Path) -> list[RunRecord]:
    """The records of the runs with a readable result in ``out``, by folder name."""
    results = (
        read_result(p.parent) for p in sorted((Path(out) / RUNS_FOLDER).glob(f"*/{RESULT_FILE}"))
    )
    return [r.record for r in results if r is not None]
