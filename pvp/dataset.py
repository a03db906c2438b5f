"""One HDF5 dataset format for PvP and kinesthetic demonstrations, in robomimic's layout.

Layout::

    data                      attrs: format, source, teacher, task, noise_augmented, seed,
                                     config_json, versions_json, env_args, total, interventions
    data/demo_<i>             attrs: num_samples, complete, placed, <episode attrs>
        actions     (T, 7)    float64  [dx, dy, dz, rx, ry, rz, gripper]
        states      (T, S)    float64  full simulator state per step
        obs/wrist_rgb (T, 128, 128, 3) uint8   single frames; see :func:`stack_frames`
        obs/ee_pose (T, 7)    float64  position + quaternion (w, x, y, z)
        obs/gripper (T, 1)    float64
        obs/expert  (T, 1)    bool     corrections only: True where the corrector acted
        obs/<extra> (T, ...)
    mask/<key>                byte strings: demo names; robomimic's filter keys, kept up to
                              date by the writer (:mod:`pvp.filter_keys`)

Crash safety: the file is opened, written and closed once per episode, so a crash (even
SIGKILL) between episodes leaves a valid file. Within an episode ``complete=True`` is set
last; a demo without it is a crash mid-write, ignored by readers and deleted on resume.

``placed`` (bool) says whether the demo ended with its object in a valid target
(:mod:`pvp.placement`); every writer of demos sets it. In files written before it existed, a
demo counts as placed when its ``placed_in`` or ``placed_target`` attribute names a target.
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
import sys
import tempfile
import time
import zlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields
from importlib import metadata
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal, Union

import h5py
import numpy as np

from pvp import filter_keys
from pvp.atomic import write_atomic
from pvp.errors import ArrayError, DatasetError, OutputError, PvpError
from pvp.locks import OutputLock, dataset_lock_file
from pvp.reversal import ACTION_DIM

LOCK_WAIT_SECONDS = 30.0  # how long an append waits for a reader to let go of the file
READ_LOCK_WAIT_SECONDS = 2.0  # how long a reader waits for a writer: an episode's write or two

log = logging.getLogger(__name__)

FORMAT = "pvp-workbench/1"
IMAGE_SHAPE = (128, 128, 3)
REQUIRED_OBS = ("wrist_rgb", "ee_pose", "gripper")
_OBS_WIDTH = {"ee_pose": (7,), "gripper": (1,), "wrist_rgb": IMAGE_SHAPE}
_RESERVED_ATTRS = ("num_samples", "complete")
_VERSIONED_PACKAGES = ("numpy", "mujoco", "h5py")

Source = Literal["pvp", "kinesthetic", "correction"]
AttrValue = Union[int, float, str, bool]  # noqa: UP007 (a runtime alias; py3.10 target)
_TEACHERS: dict[str, tuple[str, ...]] = {
    "pvp": ("none",),
    "kinesthetic": ("human", "simulated"),
    "correction": ("human", "simulated"),  # who took over the policy's rollouts
}
EXPERT_OBS = "expert"  # a correction's per-step marks: True where the corrector acted
TAKEOVER_ATTR = "takeover_step"  # a correction's first corrector step; -1: never taken over


def package_versions() -> dict[str, str]:
    """Versions of the packages that shape the data, plus Python's; missing ones are skipped."""
    out = {"python": sys.version.split()[0]}
    for name in _VERSIONED_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            log.debug("package %s not installed; version not recorded", name)
    return out


@dataclass(frozen=True)
class DatasetMeta:
    """What a dataset was collected with; fixed for the life of the file.

    Attributes:
        source: ``"pvp"``, ``"kinesthetic"`` or ``"correction"`` (a policy's rollouts, some
            taken over and finished by a corrector; see :data:`EXPERT_OBS`).
        teacher: ``"none"`` for PvP; ``"human"`` or ``"simulated"`` for kinesthetic demos;
            ``"human"`` or ``"simulated"`` for corrections.
        task: Task name (non-empty).
        noise_augmented: Whether the place poses were perturbed (see :mod:`pvp.noise`).
        seed: The collection seed.
        config: The full collection config, JSON-serialisable.
    """

    source: Source
    teacher: str
    task: str
    noise_augmented: bool
    seed: int
    config: dict[str, Any]

    def __post_init__(self) -> None:
        if self.source not in _TEACHERS:
            raise DatasetError(f"source must be one of {list(_TEACHERS)}, got {self.source!r}")
        if self.teacher not in _TEACHERS[self.source]:
            raise DatasetError(
                f"teacher for source={self.source!r} must be one of "
                f"{list(_TEACHERS[self.source])}, got {self.teacher!r}"
            )
        if not isinstance(self.task, str) or not self.task:
            raise DatasetError(f"task must be a non-empty string, got {self.task!r}")
        if not isinstance(self.noise_augmented, bool):
            raise DatasetError(
                f"noise_augmented must be True or False, got {self.noise_augmented!r}"
            )
        if (
            not isinstance(self.seed, int)
            or isinstance(self.seed, bool)
            or self.seed.bit_length() > 63
        ):
            raise DatasetError(f"seed must be an integer (64-bit), got {self.seed!r}")
        if not isinstance(self.config, dict):
            raise DatasetError(f"config must be a dict, got {type(self.config).__name__}")
        try:
            json.dumps(self.config, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise DatasetError(f"config must be JSON-serialisable: {exc}") from None

    def config_json(self) -> str:
        """The config as canonical JSON (sorted keys)."""
        return json.dumps(self.config, sort_keys=True, allow_nan=False)


@dataclass(frozen=True)
class EpisodeData:
    """One demonstration to write: its arrays and attributes, validated on construction.

    :class:`Episode` is what a reader gives back: the same fields, plus the index the file
    gave the demonstration.

    Attributes:
        actions: (T, 7), T >= 1, stored as float64.
        states: (T, S) full simulator state per step, stored as float64.
        obs: At least ``wrist_rgb`` (T, 128, 128, 3) uint8, ``ee_pose`` (T, 7) and
            ``gripper`` (T, 1); extra arrays (T, ...) are stored as given.
        attrs: Scalars (int, float, str, bool) stored as attributes of the demo group.

    Raises:
        DatasetError: A shape, dtype, name or attribute is invalid.
    """

    actions: np.ndarray
    states: np.ndarray
    obs: Mapping[str, np.ndarray]
    attrs: Mapping[str, AttrValue] = field(default_factory=dict)

    def __post_init__(self) -> None:
        actions, states, obs = _validated_episode(self.actions, self.states, self.obs)
        object.__setattr__(self, "actions", actions)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "obs", MappingProxyType(obs))
        object.__setattr__(self, "attrs", _validated_attrs(self.attrs))

    def __reduce__(self):
        # The read-only view of obs does not pickle; a worker hands its episodes to the parent.
        return EpisodeData, (self.actions, self.states, dict(self.obs), dict(self.attrs))

    @property
    def num_samples(self) -> int:
        """Number of steps T."""
        return int(self.actions.shape[0])


@dataclass(frozen=True)
class Episode:
    """One stored demonstration; arrays are read-only.

    Attributes:
        index: Its ``i`` in ``data/demo_<i>``.
        actions: (T, 7) float64.
        states: (T, S) float64.
        obs: Observation arrays by name, each (T, ...).
        attrs: The episode attributes given at write time.
    """

    index: int
    actions: np.ndarray
    states: np.ndarray
    obs: Mapping[str, np.ndarray]
    attrs: Mapping[str, AttrValue]

    @property
    def num_samples(self) -> int:
        """Number of steps T."""
        return int(self.actions.shape[0])


def stack_frames(frames: np.ndarray, t: int, n: int = 4) -> np.ndarray:
    """The last ``n`` frames up to step ``t``, oldest first, concatenated on channels.

    Steps before the start repeat the first frame, as the policy sees at the episode start.

    Args:
        frames: Frames (T, H, W, C).
        t: Current step, 0 <= t < T.
        n: Number of frames (>= 1).

    Returns:
        (H, W, C * n), same dtype as ``frames``.
    """
    frames = np.asarray(frames)
    if frames.ndim != 4:
        raise ArrayError(f"frames must have shape (T, H, W, C), got {frames.shape}")
    if not 0 <= t < frames.shape[0]:
        raise ArrayError(f"t must be in [0, {frames.shape[0] - 1}], got {t}")
    if n < 1:
        raise ArrayError(f"n must be >= 1, got {n}")
    idx = [max(0, t - n + 1 + j) for j in range(n)]
    return np.concatenate([frames[i] for i in idx], axis=-1)


def _first_line(exc: BaseException) -> str:
    # KeyError quotes its message; the others do not.
    text = str(exc.args[0] if isinstance(exc, KeyError) and exc.args else exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _not_dataset(path: Path, why: str) -> DatasetError:
    return DatasetError(f"{path} is not a pvp-workbench dataset: {why}")


def _is_locked(exc: OSError) -> bool:
    return "unable to lock file" in str(exc)


def _open_locked(path: Path, mode: str, wait: float) -> h5py.File:
    """``h5py.File(path, mode)``, waiting up to ``wait`` seconds for another process's
    lock on the file (a collection holds it while it writes an episode)."""
    deadline = time.monotonic() + wait
    while True:
        try:
            return h5py.File(path, mode)
        except OSError as exc:
            if not (_is_locked(exc) and time.monotonic() < deadline):
                raise
            time.sleep(0.05)


def _open_h5(path: Path, mode: Literal["r", "r+"]) -> h5py.File:
    """Open an existing pvp-workbench file, turning every failure into a one-line error."""
    if not path.exists():
        raise _not_dataset(path, "no such file")
    if not path.is_file():
        raise _not_dataset(path, "not a regular file")
    try:
        if not h5py.is_hdf5(path):
            raise _not_dataset(path, "not an HDF5 file")
        f = _open_locked(path, mode, READ_LOCK_WAIT_SECONDS)
    except OSError as exc:
        if _is_locked(exc):
            raise DatasetError(
                f"{path} is held open by another process (HDF5's file lock); close it there "
                "or wait for it to finish, then try again"
            ) from None
        raise _not_dataset(path, f"cannot be opened ({_first_line(exc)})") from None
    try:
        data = f.get("data")
        fmt = data.attrs.get("format") if isinstance(data, h5py.Group) else None
    except (OSError, RuntimeError, KeyError) as exc:  # damaged metadata
        f.close()
        raise _not_dataset(path, f"unreadable ({_first_line(exc)})") from None
    if fmt is None:
        f.close()
        raise _not_dataset(path, "no 'format' attribute on group 'data'")
    if fmt != FORMAT:
        f.close()
        raise _not_dataset(path, f"format {fmt!r} is not {FORMAT!r}")
    return f


def _meta_from_attrs(path: Path, attrs: h5py.AttributeManager) -> DatasetMeta:
    try:
        return DatasetMeta(
            source=str(attrs["source"]),  # type: ignore[arg-type]
            teacher=str(attrs["teacher"]),
            task=str(attrs["task"]),
            noise_augmented=bool(attrs["noise_augmented"]),
            seed=int(attrs["seed"]),
            config=json.loads(attrs["config_json"]),
        )
    except (KeyError, ValueError, DatasetError) as exc:
        raise _not_dataset(path, f"bad metadata ({exc})") from None


def _demo_index(name: str) -> int | None:
    head, _, tail = name.partition("_")
    return int(tail) if head == "demo" and tail.isdigit() else None


_READ_ERRORS = (OSError, RuntimeError, KeyError, ValueError, TypeError)


@dataclass(frozen=True)
class _DemoScan:
    """What the demos of a file are: whole, left incomplete by a crash, or damaged.

    Attributes:
        good: Indices of the complete, readable demos, sorted.
        partial: Names of demos without ``complete``: a crash mid-write.
        damaged: Why each complete demo that cannot be read is damaged, by name.
    """

    good: tuple[int, ...]
    partial: tuple[str, ...]
    damaged: Mapping[str, str]


def _demo_damage(group: h5py.Group, read_data: bool) -> str:
    """Why a complete demo cannot be read ("" if it can): its arrays' presence and shapes,
    and with ``read_data`` every stored byte (a damaged chunk fails to decompress)."""
    steps = int(group.attrs["num_samples"])
    arrays = {"actions": group["actions"], "states": group["states"]}
    arrays.update({f"obs/{key}": group["obs"][key] for key in REQUIRED_OBS})
    for name, ds in arrays.items():
        if not isinstance(ds, h5py.Dataset) or ds.ndim < 1 or ds.shape[0] != steps:
            return f"{name} does not have its {steps} steps"
    if read_data:
        for ds in arrays.values():
            ds[()]
    return ""


def _scan_demos(data: h5py.Group, read_data: bool = False) -> _DemoScan:
    """Sort the demos of ``data`` into good, partial and damaged ones."""
    good, partial, damaged = [], [], {}
    for name in data:
        i = _demo_index(name)
        if i is None:
            continue
        try:
            group = data[name]
            if not bool(group.attrs.get("complete", False)):
                partial.append(name)
                continue
            why = _demo_damage(group, read_data)
        except _READ_ERRORS as exc:
            why = f"unreadable ({_first_line(exc)})"
        if why:
            damaged[name] = why
        else:
            good.append(i)
    return _DemoScan(tuple(sorted(good)), tuple(partial), MappingProxyType(damaged))


def _describe_damage(damaged: Mapping[str, str]) -> str:
    names = sorted(damaged, key=_demo_index)
    return ", ".join(f"{name} ({damaged[name]})" for name in names)


def _was_placed(attrs: h5py.AttributeManager) -> bool:
    """A demo's ``placed`` attribute, or in older files whether it recorded a target."""
    if "placed" in attrs:
        return bool(attrs["placed"])
    return any(str(attrs.get(key, "")) for key in ("placed_in", "placed_target"))


def _attr_text(attrs: h5py.AttributeManager, *keys: str) -> str:
    """The first of ``keys`` a demo has, as text ("" if none): PvP demos name their object
    ``object``, kinesthetic ones ``plate``."""
    for key in keys:
        if key in attrs:
            value = attrs[key]
            return value.decode() if isinstance(value, bytes) else str(value)
    return ""


def _json_attr(value: Any) -> Any:
    return json.loads(json.dumps(value))


def _diff_config(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted paths where two JSON values differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for key in sorted(set(a) | set(b)):
            sub = f"{prefix}.{key}" if prefix else str(key)
            if key not in a or key not in b:
                out.append(sub)
            else:
                out.extend(_diff_config(a[key], b[key], sub))
        return out
    return [] if a == b else [prefix or "<root>"]


def _check_same_meta(path: Path, stored: DatasetMeta, wanted: DatasetMeta) -> None:
    for fld in fields(DatasetMeta):
        old, new = getattr(stored, fld.name), getattr(wanted, fld.name)
        if fld.name == "config":
            keys = _diff_config(old, _json_attr(new))
            if keys:
                raise DatasetError(
                    f"cannot resume {path}: its config differs at {', '.join(keys[:5])}; "
                    "rerun with the same settings or choose another --out"
                )
        elif old != new:
            raise DatasetError(
                f"cannot resume {path}: it was written with {fld.name}={old!r}, this run has "
                f"{fld.name}={new!r}; rerun with the same settings or choose another --out"
            )


def _check_output_location(path: Path) -> None:
    """Fail, creating nothing, unless ``path`` can be written (missing folders may be made)."""
    if path.is_dir():
        raise OutputError(f"cannot write {path}: it is a directory; give a file path with --out")
    ancestor = path.absolute().parent
    while not ancestor.exists():  # folders that do not exist yet are created on the first write
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"cannot write {path}: {ancestor} is a file, not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK) or _cannot_write_in(ancestor):
        raise OutputError(
            f"cannot write {path}: directory {ancestor} is not writable; choose another --out"
        )


def _cannot_write_in(folder: Path) -> bool:
    """Whether a file cannot be made in ``folder``, found by making (and removing) one.

    ``os.access`` says yes to root in /proc and where a server maps root to nobody (NFS's
    root_squash); the writer would fail later, naming something else.
    """
    try:
        handle, probe = tempfile.mkstemp(prefix=".probe-", dir=folder)
    except OSError:
        return True
    os.close(handle)
    os.unlink(probe)
    return False


def _as_attr(key: str, value: Any) -> AttrValue:
    if not isinstance(key, str) or not key or "/" in key or key in _RESERVED_ATTRS:
        raise DatasetError(
            f"episode attribute name {key!r} is invalid: use a non-empty string without '/', "
            f"not one of {list(_RESERVED_ATTRS)}"
        )
    if isinstance(value, np.generic):
        value = value.item()
    if not isinstance(value, (int, float, str, bool)):
        raise DatasetError(
            f"episode attribute {key!r} must be int, float, str or bool, got {type(value).__name__}"
        )
    return value


def _validated_attrs(attrs: Mapping[str, Any]) -> MappingProxyType[str, AttrValue]:
    return MappingProxyType({k: _as_attr(k, v) for k, v in attrs.items()})


def _validated_episode(
    actions: np.ndarray, states: np.ndarray, obs: Mapping[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    actions = np.asarray(actions)
    states = np.asarray(states)
    if actions.ndim != 2 or actions.shape[1] != ACTION_DIM or actions.shape[0] < 1:
        raise DatasetError(f"actions must have shape (T, 7) with T >= 1, got {actions.shape}")
    t = actions.shape[0]
    if states.ndim != 2 or states.shape[0] != t:
        raise DatasetError(f"states must have shape ({t}, S) like actions, got {states.shape}")
    for name, arr in (("actions", actions), ("states", states)):
        if not np.issubdtype(arr.dtype, np.number) or not np.all(np.isfinite(arr)):
            raise DatasetError(f"{name} must be finite numbers")
    missing = [k for k in REQUIRED_OBS if k not in obs]
    if missing:
        raise DatasetError(f"obs is missing {missing}; required: {list(REQUIRED_OBS)}")
    out: dict[str, np.ndarray] = {}
    for name, value in obs.items():
        arr = np.asarray(value)
        if not isinstance(name, str) or not name or "/" in name:
            raise DatasetError(f"obs name {name!r} is invalid: use a non-empty string without '/'")
        if arr.ndim < 1 or arr.shape[0] != t:
            raise DatasetError(f"obs/{name} must have {t} steps like actions, got {arr.shape}")
        want = _OBS_WIDTH.get(name)
        if want is not None and arr.shape[1:] != want:
            raise DatasetError(f"obs/{name} must have shape ({t}, {', '.join(map(str, want))})")
        if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_):
            raise DatasetError(f"obs/{name} must be numeric, got dtype {arr.dtype}")
        if name == EXPERT_OBS and (arr.shape[1:] != (1,) or arr.dtype != np.bool_):
            raise DatasetError(f"obs/{EXPERT_OBS} must be bool of shape ({t}, 1)")
        if name == "wrist_rgb":
            if arr.dtype != np.uint8:
                raise DatasetError(f"obs/wrist_rgb must be uint8, got {arr.dtype}")
        elif name in _OBS_WIDTH:
            arr = arr.astype(np.float64)
        out[name] = arr
    return actions.astype(np.float64), states.astype(np.float64), out


def _default_env_args(meta: DatasetMeta) -> dict[str, Any]:
    # robomimic reads env_args as {"env_name", "type", "env_kwargs"}; our env is not one of
    # its registered types, so "type" names the workbench instead of robomimic's enum.
    return {"env_name": meta.task, "type": "pvp-workbench", "env_kwargs": {}}


_METADATA_BYTES = 1 << 20  # room for HDF5's metadata of one write: about 40 kB, with margin
_GZIP_LEVEL = 4  # h5py's default for "gzip"


def _is_image(arr: np.ndarray) -> bool:
    return arr.ndim == 4 and arr.dtype == np.uint8


def _compressed_frames(episode: EpisodeData) -> dict[str, list[bytes]]:
    """Every image observation's frames, each deflated as HDF5's gzip filter stores a chunk
    (zlib at h5py's level 4): compressed once, both to size the write and to write it."""
    return {
        key: [zlib.compress(frame.tobytes(), _GZIP_LEVEL) for frame in arr]
        for key, arr in episode.obs.items()
        if _is_image(arr)
    }


def _episode_bytes(episode: EpisodeData, frames: Mapping[str, list[bytes]]) -> int:
    """The bytes writing ``episode`` adds, plus room for HDF5's metadata: its images as
    ``frames`` holds them compressed, the other arrays as they are."""
    size = _METADATA_BYTES
    for key, arr in (
        ("actions", episode.actions),
        ("states", episode.states),
        *episode.obs.items(),
    ):
        if key in frames and _is_image(arr):
            size += sum(len(frame) for frame in frames[key])
        else:
            size += int(arr.nbytes)
    return size


def _free_bytes(path: Path) -> int:
    """Bytes free to this process on the disk ``path`` is (or will be) on."""
    folder = path.absolute().parent
    while not folder.exists():
        folder = folder.parent
    return int(shutil.disk_usage(folder).free)


def _make_folders(folder: Path) -> list[Path]:
    """Make ``folder`` and its missing parents; returns those made, deepest first."""
    missing, up = [], folder
    while not up.exists():
        missing.append(up)
        up = up.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _remove_empty(missing)
        raise OutputError(
            f"cannot write {folder}: {exc.strerror or exc}; choose another --out"
        ) from None
    return missing


def _remove_empty(folders: list[Path]) -> None:
    """Remove the folders :func:`_make_folders` made, deepest first, while they are empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return


def _mb(n: int) -> str:
    return f"{n / 1e6:.1f} MB"


def _write_demo(
    f: h5py.File,
    name: str,
    episode: EpisodeData,
    attrs: Mapping[str, Any],
    frames: Mapping[str, list[bytes]],
) -> None:
    """Write one demo group into an open file; ``complete`` last, so a crash mid-way leaves a
    demo readers ignore. A failure leaves at most such a partial demo.

    Images go in as the already compressed chunks of ``frames``, one per frame, under the
    gzip filter that reads them back."""
    data = f["data"]
    if name in data:  # left by an earlier failed add_episode in this session
        del data[name]
    g = data.create_group(name)
    g.create_dataset("actions", data=episode.actions)
    g.create_dataset("states", data=episode.states)
    og = g.create_group("obs")
    for key, arr in episode.obs.items():
        if _is_image(arr):  # one chunk per frame
            images = og.create_dataset(
                key,
                shape=arr.shape,
                dtype=arr.dtype,
                chunks=(1, *arr.shape[1:]),
                compression="gzip",
                compression_opts=_GZIP_LEVEL,
            )
            origin = (0,) * (arr.ndim - 1)
            for i, chunk in enumerate(frames[key]):
                images.id.write_direct_chunk((i, *origin), chunk)
        else:
            og.create_dataset(key, data=arr)
    g.attrs["num_samples"] = episode.num_samples
    for key, value in attrs.items():
        g.attrs[key] = value
    f.flush()
    g.attrs["complete"] = True  # last: marks the demo as whole
    data.attrs["total"] = int(data.attrs["total"]) + episode.num_samples


class DatasetWriter:
    """Appends episodes to a dataset file, one durable episode at a time.

    Args:
        path: The ``.hdf5`` file to write.
        meta: What the data is collected with.
        resume: Append to an existing file with the same ``meta`` instead of refusing it.
        env_args: robomimic's ``env_args`` (stored as JSON); a workbench default if None.

    A resume deletes what a crash or a damaged write left after the last good demo and
    continues after it; damaged demos before it stay where they are, unread (see
    :class:`DatasetReader`).

    A writer holds the file's lock (:mod:`pvp.locks`, ``.<name>.lock`` beside it) from
    before it looks at the file until :meth:`close` (or the end of a ``with`` block, or of
    the process): a second writer of the same file is refused, so two runs cannot both
    append after the same last demo.

    Raises:
        DatasetError: The file exists and ``resume`` is False; or on resume, it is not a
            pvp-workbench dataset or one of its settings differs from ``meta``.
        OutputError: The location cannot be written, or another writer holds the file
            (nothing is created then).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        meta: DatasetMeta,
        resume: bool = False,
        env_args: Mapping[str, Any] | None = None,
    ) -> None:
        self._path = Path(path)
        self._meta = meta
        self._good: list[int] = []
        self._placed: list[int] = []  # the good demos that placed their object
        _check_output_location(self._path)
        made = _make_folders(self._path.absolute().parent)
        try:
            self._lock = OutputLock(dataset_lock_file(self._path), str(self._path))
            self._open(resume, env_args)
        except BaseException:
            if hasattr(self, "_lock"):
                self._lock.release()
            _remove_empty(made)
            raise

    def _open(self, resume: bool, env_args: Mapping[str, Any] | None) -> None:
        if self._path.exists():
            if not resume:
                raise DatasetError(
                    f"{self._path} already exists; pass --resume to append to it or choose "
                    "another --out"
                )
            self._good, self._interventions = self._resume()
        else:
            if resume:
                log.info("%s does not exist yet; starting a new dataset", self._path)
            self._create(dict(env_args) if env_args is not None else _default_env_args(self._meta))
            self._good, self._interventions = [], 0

    def close(self) -> None:
        """Let go of the file's lock; the writer writes no more (again: nothing)."""
        self._lock.release()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def path(self) -> Path:
        """The dataset file."""
        return self._path

    @property
    def meta(self) -> DatasetMeta:
        """The settings the data is collected with."""
        return self._meta

    @property
    def episodes(self) -> int:
        """Number of complete, readable episodes in the file."""
        return len(self._good)

    @property
    def next_index(self) -> int:
        """The ``i`` of the next ``demo_<i>``: after the last good demo."""
        return self._good[-1] + 1 if self._good else 0

    @property
    def interventions(self) -> int:
        """Number of discarded failures counted so far."""
        return self._interventions

    def _create(self, env_args: dict[str, Any]) -> None:
        # Build the empty file under a temporary name and rename it into place, so that a
        # failure leaves nothing behind and a reader never sees a file without metadata.
        self._require_space(_METADATA_BYTES, "a new dataset")
        try:
            attributes = self._new_attributes(env_args)
        except (TypeError, ValueError) as exc:  # settings JSON cannot hold
            raise OutputError(f"cannot write {self._path}: {exc}; choose another --out") from None

        def write_empty(tmp: Path) -> None:
            with h5py.File(tmp, "w") as f:
                f.create_group("data").attrs.update(attributes)

        try:
            write_atomic(self._path, write_empty)
        except OutputError as exc:
            raise OutputError(f"{exc}; choose another --out") from None
        log.info("created dataset %s", self._path)

    def _new_attributes(self, env_args: dict[str, Any]) -> dict[str, Any]:
        """The attributes of a new file's ``data`` group: its metadata, no episodes yet."""
        return {
            "format": FORMAT,
            "source": self._meta.source,
            "teacher": self._meta.teacher,
            "task": self._meta.task,
            "noise_augmented": self._meta.noise_augmented,
            "seed": self._meta.seed,
            "config_json": self._meta.config_json(),
            "versions_json": json.dumps(package_versions(), sort_keys=True),
            "env_args": json.dumps(env_args, sort_keys=True),
            "total": 0,
            "interventions": 0,
        }

    def _resume(self) -> tuple[list[int], int]:
        if not os.access(self._path, os.W_OK):
            raise OutputError(f"cannot resume {self._path}: the file is not writable")
        # Checked read-only: closing a file opened for writing rewrites it, so a refused
        # resume would change the file (its bytes, its modification time).
        with _open_h5(self._path, "r") as f:
            _check_same_meta(self._path, _meta_from_attrs(self._path, f["data"].attrs), self._meta)
        with _open_h5(self._path, "r+") as f:
            data = f["data"]
            scan = _scan_demos(data, read_data=True)
            last = scan.good[-1] if scan.good else -1
            for name in scan.partial:
                log.warning("%s: deleting %s, left incomplete by a crash", self._path, name)
                del data[name]
            for name, why in scan.damaged.items():
                if _demo_index(name) > last:
                    log.warning(
                        "%s: deleting %s after the last good demo: %s", self._path, name, why
                    )
                    del data[name]
                else:
                    log.warning("%s: %s is damaged (%s); it stays unread", self._path, name, why)
            data.attrs["total"] = int(
                sum(int(data[f"demo_{i}"].attrs["num_samples"]) for i in scan.good)
            )
            self._placed = [i for i in scan.good if _was_placed(data[f"demo_{i}"].attrs)]
            filter_keys.update(f, _demo_names(self._placed))  # a crash may have left them behind
            stored_versions = json.loads(data.attrs.get("versions_json", "{}"))
            if stored_versions != package_versions():
                log.warning(
                    "%s was written with %s, this run uses %s",
                    self._path,
                    stored_versions,
                    package_versions(),
                )
            interventions = int(data.attrs.get("interventions", 0))
        log.info("resuming %s at %d episodes", self._path, len(scan.good))
        return list(scan.good), interventions

    def _require_open(self) -> None:
        # A closed writer no longer holds the lock: another one may be writing the file.
        if not self._lock.held:
            raise RuntimeError(f"the writer of {self._path} is closed")

    def _open_append(self) -> h5py.File:
        # A reader that has the file open (``pvp-workbench info`` while a collection runs)
        # holds HDF5's file lock for a moment; wait for it rather than lose the run.
        try:
            return _open_locked(self._path, "a", LOCK_WAIT_SECONDS)
        except OSError as exc:
            if _is_locked(exc):
                raise OutputError(
                    f"cannot append to {self._path}: another process holds it open (HDF5's "
                    f"file lock) for over {LOCK_WAIT_SECONDS:.0f} s; close it there and rerun "
                    "with --resume"
                ) from None
            raise OutputError(
                f"cannot append to {self._path}: {_first_line(exc)}; choose another --out"
            ) from None

    def add_episode(
        self, episode: EpisodeData, extra_attrs: Mapping[str, AttrValue] | None = None
    ) -> int:
        """Write and close one episode; returns its index.

        Args:
            episode: The demonstration.
            extra_attrs: More scalars for the demo group (e.g. the run's seed), written after
                the episode's own; one of the same name replaces it.

        Raises:
            DatasetError: An extra attribute is invalid; the file is not touched.
            OutputError: The disk has no room for it (the file is not touched), or the write
                itself failed (a partial demo left behind is ignored by readers and deleted
                by a resume). The episodes written before stay whole either way.
        """
        self._require_open()
        attrs = {**episode.attrs, **_validated_attrs(extra_attrs or {})}
        index = self.next_index
        name = f"demo_{index}"
        frames = _compressed_frames(episode)
        self._require_space(_episode_bytes(episode, frames), name)
        try:
            with self._open_append() as f:
                _write_demo(f, name, episode, attrs, frames)
                self._good.append(index)
                if _was_placed(attrs):
                    self._placed.append(index)
                filter_keys.update(f, _demo_names(self._placed))
        except PvpError:
            raise
        except _READ_ERRORS as exc:
            raise self._write_failed(name, exc) from None
        log.debug("wrote %s (%d steps) to %s", name, episode.num_samples, self._path)
        return index

    def _require_space(self, needed: int, what: str) -> None:
        """Refuse, before the file is opened, a write the disk has no room for.

        HDF5 does not survive running out of space inside an open file (a full disk ended
        a run with a segmentation fault), so the room is checked first, with the arrays'
        uncompressed size and HDF5's metadata as the need.
        """
        free = _free_bytes(self._path)
        if free < needed:
            raise OutputError(
                f"no space for {what} in {self._path}: {_mb(free)} free on its disk, "
                f"{_mb(needed)} needed; {self._kept()}"
            )

    def _write_failed(self, what: str, exc: BaseException) -> OutputError:
        return OutputError(
            f"cannot write {what} to {self._path} ({_first_line(exc)}); "
            f"{_mb(_free_bytes(self._path))} free on its disk; {self._kept()}"
        )

    def _kept(self) -> str:
        if not self._path.exists():
            return "nothing was written"
        return (
            f"the file keeps its {self.episodes} episodes; free some space and rerun with --resume"
        )

    def add_intervention(self) -> int:
        """Count one failed, discarded episode durably; returns the new count.

        Raises:
            OutputError: The disk has no room for the count, or writing it failed.
        """
        self._require_open()
        self._require_space(_METADATA_BYTES, "the intervention count")
        try:
            with self._open_append() as f:
                attrs = f["data"].attrs
                attrs["interventions"] = int(attrs.get("interventions", 0)) + 1
                self._interventions = int(attrs["interventions"])
        except PvpError:
            raise
        except _READ_ERRORS as exc:
            raise self._write_failed("the intervention count", exc) from None
        return self._interventions

    def write_masks(self, sizes: Iterable[int]) -> None:
        """Write ``mask/<N>_demos`` (the first N placed demos) for each N, replacing old ones.

        Appends keep them right afterwards, as they do the keys every writer keeps
        (:mod:`pvp.filter_keys`).

        Raises:
            DatasetError: A size is not an integer in [1, placed demos].
        """
        self._require_open()
        checked = filter_keys.check_subset_sizes(sizes, len(self._placed))
        with self._open_append() as f:
            filter_keys.write_subsets(f, _demo_names(self._placed), checked)


def _demo_names(indices: Iterable[int]) -> list[str]:
    return [f"demo_{i}" for i in indices]


class DatasetReader:
    """Read access to a dataset; the file is opened only for the duration of each call.

    Only complete, readable demos are visible, by their index ``i`` in ``demo_<i>``
    (:attr:`indices`). A demo left incomplete by a crash is ignored; a damaged one (its arrays
    missing or unreadable) is listed in :attr:`damaged` and the rest are read.

    Args:
        path: The dataset file.
        verify: Also read every stored byte, to find damage inside the arrays (a chunk that
            no longer decompresses); without it only the demos' structure is checked.
    """

    def __init__(self, path: str | os.PathLike[str], verify: bool = False) -> None:
        self._path = Path(path)
        with _open_h5(self._path, "r") as f:
            try:
                self._load(f, verify)
            except _READ_ERRORS as exc:
                raise _not_dataset(self._path, f"unreadable ({_first_line(exc)})") from None

    def _load(self, f: h5py.File, verify: bool) -> None:
        """Read the metadata, episode lengths and masks from an open file."""
        data = f["data"]
        self._meta = _meta_from_attrs(self._path, data.attrs)
        self._versions = json.loads(data.attrs.get("versions_json", "{}"))
        self._env_args = json.loads(data.attrs.get("env_args", "{}"))
        self._interventions = int(data.attrs.get("interventions", 0))
        scan = _scan_demos(data, read_data=verify)
        if scan.partial:
            log.warning("%s: ignoring incomplete demos %s", self._path, list(scan.partial))
        if scan.damaged:
            log.warning("%s: not reading damaged %s", self._path, _describe_damage(scan.damaged))
        self._indices, self._damaged = scan.good, scan.damaged
        demos = [data[f"demo_{i}"].attrs for i in scan.good]
        self._lengths = tuple(int(attrs["num_samples"]) for attrs in demos)
        self._placed = tuple(_was_placed(attrs) for attrs in demos)
        self._objects = tuple(_attr_text(attrs, "object", "plate") for attrs in demos)
        self._slots = tuple(_attr_text(attrs, "slot") for attrs in demos)
        # A demo without a takeover is the expert's from its first step.
        self._takeovers = tuple(int(attrs.get(TAKEOVER_ATTR, 0)) for attrs in demos)
        masks = f.get("mask")
        self._masks = {
            key: tuple(s.decode() for s in masks[key][()])
            for key in (masks.keys() if isinstance(masks, h5py.Group) else ())
        }

    @property
    def path(self) -> Path:
        """The dataset file."""
        return self._path

    @property
    def meta(self) -> DatasetMeta:
        """The settings the data was collected with."""
        return self._meta

    @property
    def versions(self) -> dict[str, str]:
        """Package versions at creation time."""
        return dict(self._versions)

    @property
    def env_args(self) -> dict[str, Any]:
        """robomimic's env_args."""
        return dict(self._env_args)

    @property
    def num_episodes(self) -> int:
        """Number of complete, readable episodes."""
        return len(self._indices)

    @property
    def indices(self) -> tuple[int, ...]:
        """The ``i`` of every complete, readable ``demo_<i>``, in order (0, 1, ... unless a
        demo is damaged)."""
        return self._indices

    @property
    def damaged(self) -> Mapping[str, str]:
        """Why each damaged demo cannot be read, by name (``demo_<i>``)."""
        return self._damaged

    @property
    def lengths(self) -> tuple[int, ...]:
        """num_samples of each episode, in the order of :attr:`indices`."""
        return self._lengths

    @property
    def placed(self) -> tuple[bool, ...]:
        """Whether each episode ended with its object placed (see the module docstring), in
        the order of :attr:`indices`."""
        return self._placed

    @property
    def objects(self) -> tuple[str, ...]:
        """The object each episode placed ("" where the file does not say), in the order of
        :attr:`indices`."""
        return self._objects

    @property
    def slots(self) -> tuple[str, ...]:
        """Where each episode's object was picked up from (``slot_3``; "" where the file
        does not say), in the order of :attr:`indices`."""
        return self._slots

    @property
    def takeover_steps(self) -> tuple[int, ...]:
        """The step each episode's expert part starts at, in the order of :attr:`indices`: a
        correction's ``takeover_step`` (-1: the policy finished alone), 0 for other demos."""
        return self._takeovers

    def placed_indices(self) -> tuple[int, ...]:
        """Indices of the episodes that placed their object, in order.

        What a training loader reads by default: an unplaced demo shows a motion that did not
        end in a valid target.
        """
        return tuple(i for i, placed in zip(self._indices, self._placed, strict=True) if placed)

    @property
    def interventions(self) -> int:
        """Failed, discarded episodes counted during collection."""
        return self._interventions

    @property
    def masks(self) -> Mapping[str, tuple[str, ...]]:
        """Demo names per mask key, e.g. ``{"10_demos": ("demo_0", ...)}``."""
        return MappingProxyType(self._masks)

    def episode(self, i: int) -> Episode:
        """Load episode ``i`` (one of :attr:`indices`).

        Raises:
            DatasetError: ``demo_<i>`` is damaged.
            IndexError: There is no such episode.
        """
        if f"demo_{i}" in self._damaged:
            raise DatasetError(f"{self._path}: demo_{i} is damaged ({self._damaged[f'demo_{i}']})")
        if i not in self._indices:
            raise IndexError(
                f"no episode {i} in {self._path}: its episodes are {_ranges(self._indices)}"
            )
        with _open_h5(self._path, "r") as f:
            try:
                g = f["data"][f"demo_{i}"]
                obs = {key: _frozen(g["obs"][key][()]) for key in g["obs"]}
                attrs = {
                    k: (v.item() if isinstance(v, np.generic) else v)
                    for k, v in g.attrs.items()
                    if k not in _RESERVED_ATTRS
                }
                actions, states = _frozen(g["actions"][()]), _frozen(g["states"][()])
            except (OSError, RuntimeError, KeyError) as exc:
                raise DatasetError(
                    f"{self._path}: demo_{i} is damaged ({_first_line(exc)})"
                ) from None
        return Episode(
            index=i,
            actions=actions,
            states=states,
            obs=MappingProxyType(obs),
            attrs=MappingProxyType(attrs),
        )


def _ranges(indices: tuple[int, ...]) -> str:
    """``0-3, 5, 7-9`` for (0, 1, 2, 3, 5, 7, 8, 9); ``none`` for ()."""
    parts, start = [], None
    for k, i in enumerate(indices):
        if start is None:
            start = i
        if k + 1 == len(indices) or indices[k + 1] != i + 1:
            parts.append(str(i) if i == start else f"{start}-{i}")
            start = None
    return ", ".join(parts) or "none"


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.flags.writeable = False
    return arr


def open_dataset(path: str | os.PathLike[str], verify: bool = False) -> DatasetReader:
    """Open a dataset for reading (``verify``: see :class:`DatasetReader`).

    Raises:
        DatasetError: The file is missing, not HDF5, or not a pvp-workbench dataset.
    """
    return DatasetReader(path, verify)


@dataclass(frozen=True)
class DatasetSummary:
    """Headline numbers of a dataset.

    Attributes:
        episodes: Complete episodes, placed or not.
        unplaced: Those of them that did not place their object.
        source: ``"pvp"`` or ``"kinesthetic"``.
        teacher: Who produced kinesthetic demos (``"none"`` for PvP).
        task: Task name.
        noise_augmented: Whether place poses were perturbed.
        length_mean: Mean num_samples of the placed episodes (0.0 without any).
        length_std: Population standard deviation of num_samples of the placed episodes
            (0.0 without any).
        interventions: Failed, discarded episodes.
        total_samples: Sum of num_samples over all episodes.
        damaged: Why each damaged demo cannot be read, by name (not counted above).
        by_object: Episodes per object, by name, sorted (episodes that do not say are left
            out).
        by_slot: Episodes per slot the object was picked up from, sorted by slot number.
    """

    episodes: int
    unplaced: int
    source: str
    teacher: str
    task: str
    noise_augmented: bool
    length_mean: float
    length_std: float
    interventions: int
    total_samples: int
    damaged: Mapping[str, str] = field(default_factory=dict)
    by_object: Mapping[str, int] = field(default_factory=dict)
    by_slot: Mapping[str, int] = field(default_factory=dict)


def _counts(values: Iterable[str]) -> dict[str, int]:
    """How often each non-empty value occurs, in natural order (slot_2 before slot_10)."""
    counts: dict[str, int] = {}
    for v in values:
        if v:
            counts[v] = counts.get(v, 0) + 1
    return {k: counts[k] for k in sorted(counts, key=_natural_key)}


def _natural_key(text: str) -> list[int | str]:
    """Sort key that orders the numbers in names by value: slot_2 before slot_10."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", text)]


def summarize(path: str | os.PathLike[str], verify: bool = False) -> DatasetSummary:
    """Summarise a dataset file (raises DatasetError like :func:`open_dataset`).

    Args:
        path: The file.
        verify: Read every stored byte, to find damage inside the arrays too (see
            :class:`DatasetReader`); without it only the demos' structure is checked.
    """
    r = open_dataset(path, verify)
    lengths = np.asarray(r.lengths, dtype=float)
    placed = lengths[np.asarray(r.placed, dtype=bool)]
    return DatasetSummary(
        episodes=r.num_episodes,
        unplaced=r.num_episodes - placed.size,
        source=r.meta.source,
        teacher=r.meta.teacher,
        task=r.meta.task,
        noise_augmented=r.meta.noise_augmented,
        length_mean=float(placed.mean()) if placed.size else 0.0,
        length_std=float(placed.std()) if placed.size else 0.0,
        interventions=r.interventions,
        total_samples=int(lengths.sum()),
        damaged=r.damaged,
        by_object=_counts(r.objects),
        by_slot=_counts(r.slots),
    )


def format_summary(s: DatasetSummary) -> str:
    """A few readable lines describing a :class:`DatasetSummary`."""
    attempts = s.episodes + s.interventions
    rate = (
        f" ({100.0 * s.interventions / attempts:.1f}% of {attempts} attempts)" if attempts else ""
    )
    lengths = (
        f"length of placed demos {s.length_mean:.2f} +- {s.length_std:.2f} steps"
        if s.episodes > s.unplaced
        else "no placed demos"
    )
    return "\n".join(
        [
            f"task {s.task}: source {s.source}, teacher {s.teacher}, "
            f"noise-augmented {'yes' if s.noise_augmented else 'no'}",
            f"episodes {s.episodes} ({s.episodes - s.unplaced} placed, {s.unplaced} unplaced), "
            f"samples {s.total_samples}, {lengths}",
            f"interventions {s.interventions}{rate}",
        ]
        + ([f"episodes by object: {_format_counts(s.by_object)}"] if s.by_object else [])
        + ([f"episodes by slot picked from: {_format_counts(s.by_slot)}"] if s.by_slot else [])
        + ([f"damaged, not read: {_describe_damage(s.damaged)}"] if s.damaged else [])
    )


def _format_counts(counts: Mapping[str, int]) -> str:
    return ", ".join(f"{name} {n}" for name, n in counts.items())
