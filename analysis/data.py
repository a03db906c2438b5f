"""The datasets of a study: checking given files, collecting missing demos, content digests.

A dataset the user gives is used as it is: it must be of the right source and task and hold
enough placed demos for the largest size. A dataset the study collects lives in
``<out>/data/<label>.hdf5`` and is extended (never rewritten) to the largest size plus the
preset's validation demos: PvP by :func:`pvp.collection.run.collect`, kinesthetic demos by
the simulated teacher. Both start every episode from the shared pick-up procedure.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pvp.collection.config import CollectionConfig
from pvp.collection.run import collect
from pvp.dataset import DatasetMeta, DatasetReader, open_dataset
from pvp.errors import DatasetError
from pvp.policy.sources import first_difference, scene_layout
from pvp.sim.config import SceneConfig

from .settings import DataSpec
from .teacher import teach_simulated

DATA_FOLDER = "data"


def collected_path(out: Path, spec: DataSpec) -> Path:
    """Where a study collects the dataset ``spec``."""
    return Path(out) / DATA_FOLDER / f"{spec.label}.hdf5"


def dataset_path(out: Path, spec: DataSpec) -> Path:
    """The file of ``spec``: the given one, or where the study collects it."""
    return Path(spec.given) if spec.given is not None else collected_path(out, spec)


def check_given(spec: DataSpec, task: str, largest: int) -> DatasetReader:
    """Open a given file and check that it can serve the study.

    Raises:
        DatasetError: Not a dataset, of another source or task, or too few placed demos.
    """
    option = f"--{spec.source}"
    reader = open_dataset(spec.given)
    meta = reader.meta
    if meta.source != spec.source:
        raise DatasetError(
            f"{option} {spec.given} holds {meta.source} demos, not {spec.source}; "
            f"pass a {spec.source} dataset"
        )
    if meta.task != task:
        raise DatasetError(f"{option} {spec.given} is for task {meta.task}, not {task}")
    _check_study_scene(option, spec.given, meta, task)
    placed = len(reader.placed_indices())
    if placed < largest:
        raise DatasetError(
            f"{option} {spec.given} holds {placed} placed demos, fewer than the largest size "
            f"{largest}; give smaller --sizes or a larger file"
        )
    return reader


def _check_study_scene(option: str, given: str, meta: DatasetMeta, task: str) -> None:
    """A study collects, draws its starts and rolls out in the task's default scene: a file
    recorded in another layout (a 6-slot rack, say) is refused, not silently mixed."""
    stored = meta.scene
    if stored is None:
        return
    default = json.loads(json.dumps(dataclasses.asdict(SceneConfig(task=task))))
    diff = first_difference(scene_layout(default), scene_layout(stored))
    if diff is not None:
        raise DatasetError(
            f"{option} {given} was recorded in another scene than the study's default "
            f"{task} scene ({diff}, study vs file); give a file of the default scene"
        )


def check_collected(path: Path, spec: DataSpec, task: str, seed: int) -> None:
    """A dataset already collected in the output folder must be what this study collects.

    Raises:
        DatasetError: It was collected with other settings (another seed, noise or source).
    """
    if not path.exists():
        return
    meta = open_dataset(path).meta
    same = (meta.source, meta.task, meta.seed) == (spec.source, task, seed)
    if not same or meta.noise_augmented != spec.noise:
        raise DatasetError(
            f"{path} was collected with other settings; choose another --out or remove it"
        )


@dataclass(frozen=True)
class CollectJob:
    """One dataset to extend to ``episodes`` demos (one job of the executor).

    Attributes:
        label: The dataset's label.
        source: ``"pvp"`` or ``"kinesthetic"`` (the simulated teacher).
        noise: Noise-augmented PvP.
        path: The file.
        episodes: Demos it must hold.
        seed: The collection seed.
        task: The scene.
    """

    label: str
    source: str
    noise: bool
    path: str
    episodes: int
    seed: int
    task: str


@dataclass(frozen=True)
class CollectResult:
    """What a collection job did.

    Attributes:
        label: The dataset's label.
        episodes: Demos the file holds now.
        seconds: Wall time of the job.
    """

    label: str
    episodes: int
    seconds: float


def run_collection(job: CollectJob) -> CollectResult:
    """Extend one dataset (in a worker process)."""
    t0 = time.perf_counter()
    path = Path(job.path)
    if job.source == "pvp":
        cfg = CollectionConfig(task=job.task, noise=job.noise, seed=job.seed)
        episodes = collect(cfg, job.episodes, path, resume=True).episodes
    else:
        episodes = teach_simulated(path, job.episodes, job.seed, job.task)
    return CollectResult(job.label, episodes, time.perf_counter() - t0)


def dataset_record(
    reader: DatasetReader, spec: DataSpec, file: str, largest: int
) -> dict[str, Any]:
    """What results.json says about a dataset: where it came from and its demos' lengths.

    ``lengths`` are those of the demos the largest policies trained on (the first
    ``largest`` placed demos): the trajectory-length statistic of the report.
    """
    meta = reader.meta
    used = reader.placed_indices()[:largest]
    return {
        "label": spec.label,
        "file": file,
        "given": spec.given is not None,
        "source": meta.source,
        "teacher": meta.teacher,
        "task": meta.task,
        "noise_augmented": meta.noise_augmented,
        "seed": meta.seed,
        "episodes": reader.num_episodes,
        "placed": len(reader.placed_indices()),
        "interventions": reader.interventions,
        "used_demos": list(used),
        "lengths": [reader.lengths[i] for i in used],
    }
