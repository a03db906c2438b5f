"""One way to write a file whole or not at all: a hidden sibling, then a rename over it.

A reader never sees a half-written file, and a write cut short (a full disk, a kill) leaves
the old file as it was and no temporary one behind (a kill leaves the hidden sibling, which
the next write replaces). Files that are written in parts (datasets, checkpoints, videos)
have their own staging; everything written in one go goes through here, and the JSON files
written so are read back by :func:`read_json`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pvp.errors import DatasetError, OutputError


def temporary_sibling(path: Path, suffix: str = ".tmp") -> Path:
    """The hidden name a file is written under before it replaces ``path``."""
    path = Path(path)
    return path.with_name(f".{path.name}{suffix}")


def write_atomic(path: Path, write: Callable[[Path], None], suffix: str = ".tmp") -> None:
    """Have ``write`` fill a temporary sibling of ``path``, then rename it over ``path``.

    Args:
        path: The file to write.
        write: Writes the whole content to the path it is given.
        suffix: The temporary name's ending (a library may pick the format by it: ``.png``).

    Raises:
        OutputError: The write or the rename failed; ``path`` is as it was.
    """
    path = Path(path)
    tmp = temporary_sibling(path, suffix)
    try:
        write(tmp)
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None


def write_bytes_atomic(path: Path, content: bytes) -> None:
    """Write ``content`` to ``path`` whole or not at all (:func:`write_atomic`)."""
    write_atomic(path, lambda tmp: tmp.write_bytes(content))


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all (:func:`write_atomic`)."""
    write_atomic(path, lambda tmp: tmp.write_text(text))


def read_json(path: Path, unreadable: str) -> Any:
    """The JSON value in ``path``.

    Raises:
        DatasetError: Unreadable or not JSON: "``path`` ``unreadable`` (why)", one line.
    """
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{path} {unreadable} ({type(exc).__name__})") from None
