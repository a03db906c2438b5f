"""Appending episodes to a dataset file, one durable episode at a time."""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import h5py

from pvp import filter_keys
from pvp.atomic import write_atomic
from pvp.dataset import disk
from pvp.dataset.checks import check_same_meta
from pvp.dataset.episode import EpisodeData
from pvp.dataset.hdf5 import (
    READ_ERRORS,
    first_line,
    is_locked,
    meta_from_attrs,
    open_h5,
    open_locked,
)
from pvp.dataset.scan import demo_attrs, demo_index, scan_demos
from pvp.dataset.schema import FORMAT, AttrValue, DatasetMeta, package_versions
from pvp.dataset.storage import METADATA_BYTES, compressed_frames, episode_bytes, write_demo
from pvp.errors import DatasetError, OutputError, PvpError
from pvp.locks import OutputLock, dataset_lock_file

LOCK_WAIT_SECONDS = 30.0  # how long an append waits for a reader to let go of the file

log = logging.getLogger(__name__)


def _default_env_args(meta: DatasetMeta) -> dict[str, Any]:
    # robomimic reads env_args as {"env_name", "type", "env_kwargs"}; our env is not one of
    # its registered types, so "type" names the workbench instead of robomimic's enum.
    return {"env_name": meta.task, "type": "pvp-workbench", "env_kwargs": {}}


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
        disk.check_output_location(self._path)
        made = disk.make_folders(self._path.absolute().parent)
        try:
            self._lock = OutputLock(dataset_lock_file(self._path), str(self._path))
            self._open(resume, env_args)
        except BaseException:
            if hasattr(self, "_lock"):
                self._lock.release()
            disk.remove_empty(made)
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
        self._require_space(METADATA_BYTES, "a new dataset")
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
        with open_h5(self._path, "r") as f:
            check_same_meta(self._path, meta_from_attrs(self._path, f["data"].attrs), self._meta)
        with open_h5(self._path, "r+") as f:
            data = f["data"]
            scan = scan_demos(data, read_data=True)
            last = scan.good[-1] if scan.good else -1
            for name in scan.partial:
                log.warning("%s: deleting %s, left incomplete by a crash", self._path, name)
                del data[name]
            for name, why in scan.damaged.items():
                if demo_index(name) > last:
                    log.warning(
                        "%s: deleting %s after the last good demo: %s", self._path, name, why
                    )
                    del data[name]
                else:
                    log.warning("%s: %s is damaged (%s); it stays unread", self._path, name, why)
            data.attrs["total"] = int(
                sum(int(data[f"demo_{i}"].attrs["num_samples"]) for i in scan.good)
            )
            placed = [demo_attrs(self._path, data[f"demo_{i}"]).was_placed for i in scan.good]
            self._placed = [i for i, ok in zip(scan.good, placed, strict=True) if ok]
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
            return open_locked(self._path, "a", LOCK_WAIT_SECONDS)
        except OSError as exc:
            if is_locked(exc):
                raise OutputError(
                    f"cannot append to {self._path}: another process holds it open (HDF5's "
                    f"file lock) for over {LOCK_WAIT_SECONDS:.0f} s; close it there and rerun "
                    "with --resume"
                ) from None
            raise OutputError(
                f"cannot append to {self._path}: {first_line(exc)}; choose another --out"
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
        attrs = episode.attrs.replaced(extra_attrs or {})
        index = self.next_index
        name = f"demo_{index}"
        frames = compressed_frames(episode)
        self._require_space(episode_bytes(episode, frames), name)
        try:
            with self._open_append() as f:
                write_demo(f, name, episode, attrs, frames)
                self._good.append(index)
                if attrs.was_placed:
                    self._placed.append(index)
                filter_keys.update(f, _demo_names(self._placed))
        except PvpError:
            raise
        except READ_ERRORS as exc:
            raise self._write_failed(name, exc) from None
        log.debug("wrote %s (%d steps) to %s", name, episode.num_samples, self._path)
        return index

    def _require_space(self, needed: int, what: str) -> None:
        """Refuse, before the file is opened, a write the disk has no room for.

        HDF5 does not survive running out of space inside an open file (a full disk ended
        a run with a segmentation fault), so the room is checked first, with the arrays'
        uncompressed size and HDF5's metadata as the need.
        """
        free = disk.free_bytes(self._path)
        if free < needed:
            raise OutputError(
                f"no space for {what} in {self._path}: {disk.mb(free)} free on its disk, "
                f"{disk.mb(needed)} needed; {self._kept()}"
            )

    def _write_failed(self, what: str, exc: BaseException) -> OutputError:
        return OutputError(
            f"cannot write {what} to {self._path} ({first_line(exc)}); "
            f"{disk.mb(disk.free_bytes(self._path))} free on its disk; {self._kept()}"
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
        self._require_space(METADATA_BYTES, "the intervention count")
        try:
            with self._open_append() as f:
                attrs = f["data"].attrs
                attrs["interventions"] = int(attrs.get("interventions", 0)) + 1
                self._interventions = int(attrs["interventions"])
        except PvpError:
            raise
        except READ_ERRORS as exc:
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
