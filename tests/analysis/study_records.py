"""Typed records of a study made by hand, for the tests of what reads them (statistics, the
report, the tables): rollouts, run records and whole results."""

from __future__ import annotations

from collections.abc import Sequence

from analysis.results import DatasetRecord, StartsRecord, StudyResults
from analysis.runs import ConfigRecord, RunRecord
from analysis.settings import StudySettings
from pvp.evaluation.rollout import RolloutRecord
from pvp.outcomes import FailureMode

PLATES = ("green_plate", "blue_plate", "red_plate", "wheat_straw_plate")
HOMES = ("slot_0", "slot_3", "slot_6", "slot_9")


def rollout(
    index: int,
    success: bool,
    own_target: bool | None = None,
    steps: int | None = None,
    failure: FailureMode | str | None = None,
    object_name: str | None = None,
) -> RolloutRecord:
    """Start ``index``'s rollout: plate ``index mod 4`` from its slot; a success is back in
    its own slot after 20 steps unless told otherwise, a failure a timeout after 100."""
    own = success if own_target is None else own_target
    home = HOMES[index % 4]
    return RolloutRecord(
        index=index,
        seed=100 + index,
        object_name=PLATES[index % 4] if object_name is None else object_name,
        home=home,
        success=bool(success),
        target=(home if own else "slot_1") if success else "",
        own_target=bool(own),
        steps=(20 if success else 100) if steps is None else steps,
        release_step=15 if success else -1,
        failure=None if success else (failure or FailureMode.TIMEOUT),
        reason="",
    )


def rollouts(outcomes: Sequence[int | bool]) -> tuple[RolloutRecord, ...]:
    """One rollout per outcome, start by start."""
    return tuple(rollout(i, bool(ok)) for i, ok in enumerate(outcomes))


def config_json(
    arm: str, demos: int, seed: int, dataset: str | None = None, head: str = "gmm"
) -> dict:
    """A run config's JSON with the fields the report reads (a planned run's has more)."""
    spec = {"train": {"steps": 10}, "network": {"head": head, "modes": 5, "chunk": 1}}
    return {"arm": arm, "dataset": dataset or arm, "demos": demos, "seed": seed, "spec": spec}


def run_record(
    arm: str,
    demos: int,
    seed: int,
    made: Sequence[RolloutRecord],
    dataset: str | None = None,
    head: str = "gmm",
) -> RunRecord:
    """The record of ``arm``'s policy at ``demos`` and ``seed`` that rolled out ``made``."""
    config = ConfigRecord.from_json(config_json(arm, demos, seed, dataset, head))
    key = f"{arm}-n{demos}-s{seed}"
    return RunRecord(key, config, {}, tuple(range(demos)), (), (), (), {}, tuple(made))


def dataset(label: str, source: str = "pvp", noisy: bool = True, lengths=(10, 12)) -> DatasetRecord:
    """A collected dataset's record whose used demos have ``lengths``."""
    teacher = "simulated" if source == "kinesthetic" else "none"
    used = tuple(range(len(lengths)))
    return DatasetRecord(
        label=label,
        file=f"data/{label}.hdf5",
        given=False,
        source=source,
        teacher=teacher,
        task="dishrack",
        noise_augmented=noisy,
        seed=0,
        episodes=len(lengths),
        placed=len(lengths),
        interventions=0,
        used_demos=used,
        lengths=tuple(lengths),
    )


def study_results(
    settings: StudySettings,
    runs: Sequence[RunRecord],
    datasets: Sequence[DatasetRecord] | None = None,
) -> StudyResults:
    """A finished study's results: its starts hold plate ``i mod 4`` at start ``i``; without
    ``datasets``, each of the settings' datasets is collected with :func:`dataset`."""
    n = settings.rollouts
    starts = StartsRecord(
        "starts.npz",
        "0" * 64,
        n,
        settings.seed,
        tuple(PLATES[i % 4] for i in range(n)),
        tuple(HOMES[i % 4] for i in range(n)),
    )
    if datasets is None:
        datasets = [dataset(d.label, d.source, d.noise) for d in settings.datasets]
    return StudyResults(settings, starts, tuple(datasets), tuple(runs))
