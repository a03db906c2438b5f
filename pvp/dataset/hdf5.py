"""Opening a dataset file: waiting out another process's lock, and one line for any failure."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Literal

import h5py

from pvp.dataset.schema import FORMAT, DatasetMeta
from pvp.errors import DatasetError
from pvp.renames import current_config_json

READ_LOCK_WAIT_SECONDS = 2.0  # how long a reader waits for a writer: an episode's write or two
# What reading a damaged file raises, in h5py and in the values it returns.
READ_ERRORS = (OSError, RuntimeError, KeyError, ValueError, TypeError)


def first_line(exc: BaseException) -> str:
    # KeyError quotes its message; the others do not.
    text = str(exc.args[0] if isinstance(exc, KeyError) and exc.args else exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def not_dataset(path: Path, why: str) -> DatasetError:
    return DatasetError(f"{path} is not a pvp-workbench dataset: {why}")


def is_locked(exc: OSError) -> bool:
    return "unable to lock file" in str(exc)


def open_locked(path: Path, mode: str, wait: float) -> h5py.File:
    """``h5py.File(path, mode)``, waiting up to ``wait`` seconds for another process's
    lock on the file (a collection holds it while it writes an episode)."""
    deadline = time.monotonic() + wait
    while True:
        try:
            return h5py.File(path, mode)
        except OSError as exc:
            if not (is_locked(exc) and time.monotonic() < deadline):
                raise
            time.sleep(0.05)


def open_h5(path: Path, mode: Literal["r", "r+"]) -> h5py.File:
    """Open an existing pvp-workbench file, turning every failure into a one-line error."""
    if not path.exists():
        raise not_dataset(path, "no such file")
    if not path.is_file():
        raise not_dataset(path, "not a regular file")
    try:
        if not h5py.is_hdf5(path):
            raise not_dataset(path, "not an HDF5 file")
        f = open_locked(path, mode, READ_LOCK_WAIT_SECONDS)
    except OSError as exc:
        if is_locked(exc):
            raise DatasetError(
                f"{path} is held open by another process (HDF5's file lock); close it there "
                "or wait for it to finish, then try again"
            ) from None
        raise not_dataset(path, f"cannot be opened ({first_line(exc)})") from None
    try:
        data = f.get("data")
        fmt = data.attrs.get("format") if isinstance(data, h5py.Group) else None
    except (OSError, RuntimeError, KeyError) as exc:  # damaged metadata
        f.close()
        raise not_dataset(path, f"unreadable ({first_line(exc)})") from None
    if fmt is None:
        f.close()
        raise not_dataset(path, "no 'format' attribute on group 'data'")
    if fmt != FORMAT:
        f.close()
        raise not_dataset(path, f"format {fmt!r} is not {FORMAT!r}")
    return f


def meta_from_attrs(path: Path, attrs: h5py.AttributeManager) -> DatasetMeta:
    try:
        return DatasetMeta(
            source=str(attrs["source"]),  # type: ignore[arg-type]
            teacher=str(attrs["teacher"]),
            task=str(attrs["task"]),
            noise_augmented=bool(attrs["noise_augmented"]),
            seed=int(attrs["seed"]),
            config=current_config_json(json.loads(attrs["config_json"])),
        )
    except (KeyError, ValueError, DatasetError) as exc:
        raise not_dataset(path, f"bad metadata ({exc})") from None
