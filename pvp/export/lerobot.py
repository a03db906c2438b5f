"""A dataset as a LeRobotDataset v3.0 folder, the format LeRobot's ``LeRobotDataset`` reads.

Layout of the folder::

    meta/info.json              codebase version, fps, features, totals, path templates
    meta/stats.json             per-feature statistics over every frame (:mod:`.stats`)
    meta/tasks.parquet          the task texts (index) and their task_index
    meta/episodes/chunk-000/file-000.parquet
                                one row per episode: length, tasks, where its frames and
                                video lie, its statistics, and placed, source, teacher,
                                object, slot and the HDF5 demo it came from
    meta/pvp_workbench.json     what the format has no place for: the collection's config,
                                seed, noise, package versions, interventions, filter keys
    data/chunk-CCC/file-FFF.parquet         frames (:mod:`.files`)
    videos/observation.images.wrist/chunk-CCC/file-FFF.mp4

Each frame row has ``action`` (7: translation, rotation vector, gripper),
``observation.state`` (8: the TCP position, its quaternion w, x, y, z, and the gripper
command), every other per-step vector of the HDF5 ``obs/`` as ``observation.<name>``,
``timestamp`` (frame_index / fps) and the indices ``frame_index``, ``episode_index``,
``index`` (over the whole dataset) and ``task_index``. The task text is the collection's
query. Every episode is exported, placed or not; its row says which.

The folder is built under a temporary name beside ``out`` and renamed at the end, so ``out``
is either a whole export or absent.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pvp.dataset import IMAGE_SHAPE, DatasetReader, Episode, open_dataset
from pvp.errors import ConfigError, DatasetError, OutputError
from pvp.export import files, stats
from pvp.tasks import TASK_TABLE

log = logging.getLogger(__name__)

CODEBASE_VERSION = "v3.0"
ROBOT_TYPE = "franka_panda"
VIDEO_KEY = "observation.images.wrist"
STATE_KEY = "observation.state"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
TASKS_PATH = "meta/tasks.parquet"
PROVENANCE_PATH = "meta/pvp_workbench.json"
ACTION_NAMES = ("dx", "dy", "dz", "rx", "ry", "rz", "gripper")
STATE_NAMES = ("tcp_x", "tcp_y", "tcp_z", "tcp_qw", "tcp_qx", "tcp_qy", "tcp_qz", "gripper")
_STATE_OBS = ("ee_pose", "gripper")  # the HDF5 observations observation.state is made of
_INDEX_FEATURES = {
    "timestamp": "float32",
    "frame_index": "int64",
    "episode_index": "int64",
    "index": "int64",
    "task_index": "int64",
}
_EPISODE_TEXT_ATTRS = ("object", "slot")
_OWN_COLUMN_ATTRS = frozenset({*_EPISODE_TEXT_ATTRS, "placed", "source"})
ATTR_PREFIX = "pvp/"  # the demo's other attributes: pvp/regrasps, pvp/placed_target...


@dataclass(frozen=True)
class LeRobotExportConfig:
    """How the export cuts its files.

    Attributes:
        max_file_frames: Frames per data file and per video before the next episode starts a
            new pair (an episode never straddles two). At 128x128 and 5 fps, 20,000 frames
            keep a video well under LeRobot's 200 MB per file.
    """

    max_file_frames: int = 20_000

    def __post_init__(self) -> None:
        n = self.max_file_frames
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise ConfigError(f"max_file_frames must be a positive integer, got {n!r}")


@dataclass(frozen=True)
class LeRobotExport:
    """What an export wrote.

    Attributes:
        out: The folder.
        episodes: Episodes exported (every readable demo of the file).
        placed: How many of them placed their object.
        frames: Frames exported.
        tasks: The task texts.
        files: Data files (and as many videos).
        bytes: Size of the folder on disk.
    """

    out: Path
    episodes: int
    placed: int
    frames: int
    tasks: tuple[str, ...]
    files: int
    bytes: int


@dataclass(frozen=True)
class _Layout:
    """What every frame row holds, fixed by the file's first episode."""

    fps: int
    task: str
    extra_obs: tuple[tuple[str, int], ...]  # (name, width) of the other per-step vectors
    skipped_obs: tuple[str, ...]  # observations the rows have no place for

    def features(self) -> dict[str, dict[str, Any]]:
        """info.json's ``features``."""
        out: dict[str, dict[str, Any]] = {
            "action": _vector_feature(ACTION_NAMES),
            STATE_KEY: _vector_feature(STATE_NAMES),
        }
        for name, width in self.extra_obs:
            out[f"observation.{name}"] = {"dtype": "float32", "shape": [width], "names": None}
        out[VIDEO_KEY] = {
            "dtype": "video",
            "shape": list(IMAGE_SHAPE),
            "names": ["height", "width", "channels"],
            "info": {
                "video.height": IMAGE_SHAPE[0],
                "video.width": IMAGE_SHAPE[1],
                "video.codec": files.VIDEO_CODEC,
                "video.pix_fmt": "yuv420p",
                "video.is_depth_map": False,
                "video.fps": self.fps,
                "video.channels": IMAGE_SHAPE[2],
                "has_audio": False,
            },
        }
        for name, dtype in _INDEX_FEATURES.items():
            out[name] = {"dtype": dtype, "shape": [1], "names": None}
        return out


def _vector_feature(names: Sequence[str]) -> dict[str, Any]:
    return {"dtype": "float32", "shape": [len(names)], "names": list(names)}


def _frame_rate(reader: DatasetReader) -> int:
    """Steps per second of the file's demos, an integer as LeRobot's ``fps`` must be."""
    rate = reader.meta.rate_hz
    if rate is None:
        raise DatasetError(
            f"{reader.path} does not say its data rate (its config has neither reversal.dt nor "
            "rate_hz); it was not written by collect or teach"
        )
    if abs(rate - round(rate)) > 1e-6 or round(rate) < 1:
        raise DatasetError(
            f"{reader.path} runs at {rate:g} steps/s; LeRobot needs a whole number of frames/s"
        )
    return int(round(rate))


def _task_text(reader: DatasetReader) -> str:
    """The collection's query; a file without one (kinesthetic teaching) gets its task's
    default query, the objects a collection on that task would name."""
    if reader.meta.query is not None:
        return reader.meta.query
    task = TASK_TABLE.get(reader.meta.task)
    return reader.meta.task if task is None else task.default_query


def _layout(reader: DatasetReader, first: Episode) -> _Layout:
    extra, skipped = [], []
    for name, arr in first.obs.items():
        if name == "wrist_rgb" or name in _STATE_OBS:
            continue
        if arr.ndim == 2 and np.issubdtype(arr.dtype, np.number):
            extra.append((name, int(arr.shape[1])))
        else:
            skipped.append(name)
    if skipped:
        log.warning("%s: observations %s have no column in the export", reader.path, skipped)
    return _Layout(_frame_rate(reader), _task_text(reader), tuple(extra), tuple(skipped))


def _check_like_first(ep: Episode, layout: _Layout) -> None:
    wanted = dict(layout.extra_obs)
    have = {n: a.shape[1] for n, a in ep.obs.items() if n in wanted and a.ndim == 2}
    if have != wanted or ep.obs["wrist_rgb"].shape[1:] != IMAGE_SHAPE:
        raise DatasetError(
            f"demo_{ep.index} has other observations than the first demo "
            f"({sorted(have.items())} against {sorted(wanted.items())}); a LeRobot dataset holds "
            "one layout"
        )


def _vectors(values: np.ndarray) -> pa.Array:
    """(F, D) values as a float32 column: fixed-size lists, or plain numbers where D is 1 (a
    shape-(1,) feature is a scalar column to LeRobot)."""
    values = np.ascontiguousarray(values, dtype=np.float32)
    if values.shape[1] == 1:
        return pa.array(values[:, 0])
    return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])


def _state(ep: Episode) -> np.ndarray:
    return np.concatenate([ep.obs["ee_pose"], ep.obs["gripper"]], axis=1)


def _frame_table(ep: Episode, episode_index: int, first_index: int, layout: _Layout) -> pa.Table:
    """One episode's frame rows."""
    steps = ep.num_samples
    frame_index = np.arange(steps, dtype=np.int64)
    columns: dict[str, pa.Array] = {"action": _vectors(ep.actions), STATE_KEY: _vectors(_state(ep))}
    for name, _ in layout.extra_obs:
        columns[f"observation.{name}"] = _vectors(ep.obs[name])
    columns["timestamp"] = pa.array((frame_index / layout.fps).astype(np.float32))
    columns["frame_index"] = pa.array(frame_index)
    columns["episode_index"] = pa.array(np.full(steps, episode_index, dtype=np.int64))
    columns["index"] = pa.array(first_index + frame_index)
    columns["task_index"] = pa.array(np.zeros(steps, dtype=np.int64))  # one task per export
    return pa.table(columns)


class _StatsSum:
    """Every frame's vectors and pixel counts, for meta/stats.json."""

    def __init__(self) -> None:
        self.vectors: dict[str, list[np.ndarray]] = {}
        self.pixels = np.zeros((3, 256), dtype=np.int64)
        self.frames = 0

    def episode(self, table: pa.Table, rgb: np.ndarray) -> dict[str, dict[str, Any]]:
        """Add one episode; returns its own statistics."""
        own: dict[str, dict[str, Any]] = {}
        for name in table.column_names:
            column = table.column(name).combine_chunks()
            if pa.types.is_fixed_size_list(column.type):
                values = column.flatten().to_numpy().reshape(len(column), -1)
            else:
                values = column.to_numpy().reshape(-1, 1)
            self.vectors.setdefault(name, []).append(values)
            own[name] = stats.vector_stats(values)
        histogram = stats.pixel_histogram(rgb)
        self.pixels += histogram
        self.frames += len(rgb)
        own[VIDEO_KEY] = stats.image_stats(histogram, len(rgb))
        return own

    def total(self) -> dict[str, dict[str, Any]]:
        out = {name: stats.vector_stats(np.concatenate(v)) for name, v in self.vectors.items()}
        out[VIDEO_KEY] = stats.image_stats(self.pixels, self.frames)
        return out


def _episode_row(
    reader: DatasetReader,
    ep: Episode,
    episode_index: int,
    first_index: int,
    where: files.Placement,
    task: str,
    own_stats: dict[str, dict[str, Any]],
) -> dict[str, Any]:
    """One row of meta/episodes: LeRobot's columns, then what a PvP demo is."""
    video = f"videos/{VIDEO_KEY}"
    row: dict[str, Any] = {
        "episode_index": episode_index,
        "tasks": [task],
        "length": ep.num_samples,
        "data/chunk_index": where.chunk_index,
        "data/file_index": where.file_index,
        "dataset_from_index": first_index,
        "dataset_to_index": first_index + ep.num_samples,
        f"{video}/chunk_index": where.chunk_index,
        f"{video}/file_index": where.file_index,
        f"{video}/from_timestamp": where.from_timestamp,
        f"{video}/to_timestamp": where.to_timestamp,
        "meta/episodes/chunk_index": 0,
        "meta/episodes/file_index": 0,
        "placed": reader.placed[episode_index],
        # a demo's own source (a corrected rollout's) before the file's
        "source": str(ep.attrs.get("source", reader.meta.source)),
        "teacher": reader.meta.teacher,
        "hdf5_demo": f"demo_{ep.index}",
    }
    for attr in _EPISODE_TEXT_ATTRS:
        row[attr] = str(ep.attrs.get(attr, ""))
    for attr, value in ep.attrs.items():
        if attr not in _OWN_COLUMN_ATTRS:
            row[f"{ATTR_PREFIX}{attr}"] = value
    for feature, values in own_stats.items():
        for stat, value in values.items():
            row[f"stats/{feature}/{stat}"] = value
    return row


def _attr_column(values: list[Any]) -> pa.Array:
    """One ``pvp/<attr>`` column: null where a demo lacks the attribute; booleans, integers
    and floats as such, any other mix as text."""
    present = [v for v in values if v is not None]
    kinds = {type(v) for v in present}
    if kinds <= {bool}:
        return pa.array(values, pa.bool_())
    if kinds <= {int}:
        return pa.array(values, pa.int64())
    if kinds <= {int, float}:
        return pa.array([None if v is None else float(v) for v in values], pa.float64())
    return pa.array([None if v is None else str(v) for v in values], pa.string())


def _episodes_table(rows: list[dict[str, Any]]) -> pa.Table:
    """meta/episodes from its rows; the demos' own attributes may differ from demo to demo."""
    attrs = sorted({key for row in rows for key in row if key.startswith(ATTR_PREFIX)})
    table = pa.Table.from_pylist([{k: v for k, v in r.items() if k not in attrs} for r in rows])
    for key in attrs:
        table = table.append_column(key, _attr_column([row.get(key) for row in rows]))
    return table


def _tasks_table(tasks: Sequence[str]) -> pa.Table:
    """meta/tasks.parquet as pandas writes a frame indexed by the task text, so that
    ``pandas.read_parquet`` (LeRobot's reader) gives the texts back as its index."""
    table = pa.table(
        {"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(list(tasks))}
    )
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.0.0",
    }  # fmt: skip
    return table.replace_schema_metadata({"pandas": json.dumps(pandas_meta)})


def _write_json(path: Path, value: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(value, indent=2, allow_nan=False) + "\n")


def _info(layout: _Layout, episodes: int, frames: int, config: LeRobotExportConfig) -> dict:
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": ROBOT_TYPE,
        "total_episodes": episodes,
        "total_frames": frames,
        "total_tasks": 1,
        "chunks_size": files.CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": layout.fps,
        "splits": {"train": f"0:{episodes}"},
        "data_path": files.DATA_PATH,
        "video_path": files.VIDEO_PATH,
        "features": layout.features(),
    }


def _provenance(reader: DatasetReader, source: Path, layout: _Layout) -> dict[str, Any]:
    meta = reader.meta
    return {
        "source_file": str(source),
        "source": meta.source,
        "teacher": meta.teacher,
        "task": meta.task,
        "noise_augmented": meta.noise_augmented,
        "seed": meta.seed,
        "config": meta.config,
        "versions": reader.versions,
        "interventions": reader.interventions,
        "filter_keys": {key: list(names) for key, names in reader.masks.items()},
        "observations_not_exported": list(layout.skipped_obs),
        "damaged_demos_not_exported": sorted(reader.damaged),
    }


def _write_all(
    reader: DatasetReader,
    source: Path,
    first: Episode,
    layout: _Layout,
    root: Path,
    config: LeRobotExportConfig,
    on_episode: Callable[[int, int], None] | None,
) -> tuple[int, int]:
    """Write the whole folder under ``root``; returns (frames, data files)."""
    out = files.EpisodeFiles(root, VIDEO_KEY, layout.fps, IMAGE_SHAPE[:2], config.max_file_frames)
    totals, rows, frames = _StatsSum(), [], 0
    try:
        for k, i in enumerate(reader.indices):
            ep = first if k == 0 else reader.episode(i)
            _check_like_first(ep, layout)
            table = _frame_table(ep, k, frames, layout)
            where = out.add(table, ep.obs["wrist_rgb"])
            own = totals.episode(table, ep.obs["wrist_rgb"])
            rows.append(_episode_row(reader, ep, k, frames, where, layout.task, own))
            frames += ep.num_samples
            if on_episode is not None:
                on_episode(k + 1, len(reader.indices))
    except BaseException:
        out.abandon()  # the failure, not a check of what it left, is the news
        raise
    out.close()
    (root / EPISODES_PATH).parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(_episodes_table(rows), root / EPISODES_PATH)
    pq.write_table(_tasks_table([layout.task]), root / TASKS_PATH)
    _write_json(root / "meta/info.json", _info(layout, len(rows), frames, config))
    _write_json(root / "meta/stats.json", totals.total())
    _write_json(root / PROVENANCE_PATH, _provenance(reader, source, layout))
    return frames, out.files


def _check_out(out: Path, force: bool) -> None:
    if out.exists() and not force:
        raise OutputError(f"{out} already exists; choose another OUT or pass --force to replace it")
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out} is a file, not a folder; choose another OUT")
    parent = out.absolute().parent
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"{parent} is a file, not a folder; choose another OUT")


def made_in(out: Path) -> Path:
    """The folder an export to ``out`` is built in before its rename: ``out``'s own."""
    return out.absolute().parent


def _missing_folders(folder: Path) -> list[Path]:
    """``folder`` and its parents that do not exist yet, deepest first."""
    missing = []
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    return missing


def _remove_empty(folders: list[Path]) -> None:
    for folder in folders:  # deepest first
        try:
            folder.rmdir()
        except OSError:
            return


def _folder_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def _move_into_place(tmp: Path, out: Path) -> None:
    """Rename the finished folder to ``out``; an old ``out`` (``--force``) goes only once the
    new one is whole."""
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(dir=out.absolute().parent, prefix=f".{out.name}.old."))
        os.replace(out, old / out.name)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def export_lerobot(
    source: str | os.PathLike[str],
    out: str | os.PathLike[str],
    config: LeRobotExportConfig | None = None,
    force: bool = False,
    on_episode: Callable[[int, int], None] | None = None,
) -> LeRobotExport:
    """Write the dataset ``source`` as a LeRobotDataset v3.0 folder ``out``.

    Args:
        source: A pvp-workbench HDF5 dataset.
        out: The folder to create.
        config: How to cut the files (defaults: :class:`LeRobotExportConfig`).
        force: Replace an existing ``out`` (only once the new export is whole).
        on_episode: Called with (episodes done, episodes in all) after each episode.

    Raises:
        DatasetError: ``source`` is not a dataset, holds no episode, or its demos differ.
        OutputError: ``out`` exists (without ``force``) or cannot be written; nothing is left
            behind then.
    """
    source, out = Path(source), Path(out)
    config = config or LeRobotExportConfig()
    reader = open_dataset(source)
    if not reader.indices:
        raise DatasetError(f"{source} holds no episodes; there is nothing to export")
    first = reader.episode(reader.indices[0])
    layout = _layout(reader, first)  # a file LeRobot cannot hold is refused here
    _check_out(out, force)
    made = _missing_folders(out.absolute().parent)
    try:
        for folder in reversed(made):
            folder.mkdir()
        tmp = Path(tempfile.mkdtemp(dir=made_in(out), prefix=f".{out.name}.", suffix=".tmp"))
    except OSError as exc:
        _remove_empty(made)
        why = exc.strerror or exc
        raise OutputError(f"cannot write {out}: {why}; choose another OUT") from None
    try:
        frames, data_files = _write_all(reader, source, first, layout, tmp, config, on_episode)
        size = _folder_bytes(tmp)
        _move_into_place(tmp, out)
    except BaseException as exc:  # a full disk, a bad demo, Ctrl-C: nothing stays behind
        free = shutil.disk_usage(tmp.parent).free / 1e6
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_empty(made)
        if isinstance(exc, OSError):  # OutputError too: a video that lost frames
            raise OutputError(
                f"cannot write {out}: {exc.strerror or exc} ({free:.1f} MB free on its disk); "
                "nothing was written"
            ) from None
        raise
    return LeRobotExport(
        out=out,
        episodes=len(reader.indices),
        placed=sum(reader.placed),
        frames=frames,
        tasks=(layout.task,),
        files=data_files,
        bytes=size,
    )
