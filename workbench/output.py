"""Writing command outputs so that bad input leaves nothing half-written."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from pvp.atomic import write_bytes_atomic
from pvp.errors import OutputError, PvpError
from pvp.words import counted


def check_writable_dir(
    path: Path, names: tuple[str, ...] = (), force: bool = True, option: str = "--out"
) -> None:
    """Fail early, creating nothing, if ``path`` cannot become a writable folder.

    Args:
        path: The output folder.
        names: The files the command will write into it.
        force: Whether files of those names already there may be replaced.
        option: What the messages call the folder: the option or form field that gave it.

    Raises:
        OutputError: The folder cannot be written, or (without ``force``) it already holds
            one of ``names``.
    """
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise OutputError(f"{option} {path} is a file, not a folder; pass a folder path")
        if not os.access(path, os.W_OK | os.X_OK) or _cannot_make_in(path):
            raise OutputError(f"{option} {path} is not writable; choose a folder you can write")
        taken = [name for name in names if (path / name).exists()]
        if taken and not force:
            raise OutputError(
                f"{option} {path} already holds {', '.join(taken)}; pass --force to replace "
                f"them or choose another {option}"
            )
        return
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"cannot create {option} {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK) or _cannot_make_in(parent):
        raise OutputError(f"cannot create {option} {path}: {parent} is not writable")


DATASET_SUFFIXES = (".hdf5", ".h5")


def check_dataset_name(path: Path, option: str = "--out") -> None:
    """Refuse a dataset path without an HDF5 ending (the Datasets tab and ``info`` look for
    ``.hdf5`` and ``.h5``; ``x.txt`` would be written and then not found).

    Raises:
        OutputError: With the fix in its message.
    """
    if Path(path).suffix not in DATASET_SUFFIXES:
        raise OutputError(
            f"{option} {path} is not an HDF5 file name; give one ending in .hdf5, such as "
            "data/demos.hdf5"
        )


def _cannot_make_in(folder: Path) -> bool:
    """Whether a folder cannot be made in ``folder``, found by making (and removing) one.

    ``os.access`` says yes to root everywhere, /proc and read-only mounts included, and the
    command would then fail at its first write, after its work.
    """
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".probe-", dir=folder))
    except OSError:
        return True
    return False


def write_files(folder: Path, files: dict[str, bytes]) -> None:
    """Create ``folder`` if needed and write every file (each via a temporary name)."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for name, content in files.items():
            write_bytes_atomic(folder / name, content)
    except OutputError as exc:  # one file's write, cut short: the earlier files are whole
        raise OutputError(f"{exc} ({_free_megabytes(folder)} free on its disk)") from None
    except OSError as exc:
        free = _free_megabytes(folder)
        raise OutputError(
            f"cannot write to {folder}: {exc.strerror} ({free} free on its disk)"
        ) from None


def _free_megabytes(folder: Path) -> str:
    while not folder.exists():
        folder = folder.parent
    return f"{shutil.disk_usage(folder).free / 1e6:.1f} MB"


def dataset_kept(path: Path, noun: str) -> str:
    """What a dataset file holds after an interrupted command, for the one-line report.

    Args:
        path: The dataset file.
        noun: What its episodes are called, singular ("demo").
    """
    from pvp.dataset import open_dataset

    path = Path(path)
    if not path.is_file():
        return f"nothing was written to {path}"
    try:
        count = open_dataset(path).num_episodes
    except PvpError as exc:
        return f"{path} could not be read back ({exc})"
    return f"{path} keeps {counted(count, noun)}; rerun with --resume to continue"


def written_so_far(out: Path, resume: bool) -> tuple[int, int]:
    """(demos, discarded attempts) already in a file this run appends to; (0, 0) otherwise.

    Raises:
        DatasetError: ``out`` is to be resumed but is not a dataset.
    """
    if not (resume and out.exists()):
        return 0, 0
    from pvp.dataset import open_dataset

    reader = open_dataset(out)
    return reader.num_episodes, reader.interventions
