"""Where a dataset goes on disk: whether it can be written there, and the room left."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from pvp.errors import OutputError


def check_output_location(path: Path) -> None:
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


def free_bytes(path: Path) -> int:
    """Bytes free to this process on the disk ``path`` is (or will be) on."""
    folder = path.absolute().parent
    while not folder.exists():
        folder = folder.parent
    return int(shutil.disk_usage(folder).free)


def make_folders(folder: Path) -> list[Path]:
    """Make ``folder`` and its missing parents; returns those made, deepest first."""
    missing, up = [], folder
    while not up.exists():
        missing.append(up)
        up = up.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        remove_empty(missing)
        raise OutputError(
            f"cannot write {folder}: {exc.strerror or exc}; choose another --out"
        ) from None
    return missing


def remove_empty(folders: list[Path]) -> None:
    """Remove the folders :func:`make_folders` made, deepest first, while they are empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return


def mb(n: int) -> str:
    return f"{n / 1e6:.1f} MB"
