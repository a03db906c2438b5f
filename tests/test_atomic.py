"""The one atomic writer: a file is replaced whole or left as it was, with no litter."""

from __future__ import annotations

import ast
import errno
from pathlib import Path

import pytest

from pvp.atomic import temporary_sibling, write_atomic, write_bytes_atomic, write_text_atomic
from pvp.errors import OutputError


def test_a_write_replaces_the_file_and_leaves_only_it(tmp_path: Path) -> None:
    path = tmp_path / "eval.json"
    path.write_text("old")
    write_text_atomic(path, "new")
    assert path.read_text() == "new" and list(tmp_path.iterdir()) == [path]
    write_bytes_atomic(path, b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"


def test_a_write_cut_short_keeps_the_old_file_and_removes_the_part(tmp_path: Path) -> None:
    path = tmp_path / "starts.npz"
    path.write_bytes(b"whole")

    def fills_the_disk(tmp: Path) -> None:
        tmp.write_bytes(b"half")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OutputError, match=r"cannot write .*starts.npz: No space left on device"):
        write_atomic(path, fills_the_disk, suffix=".tmp.npz")
    assert path.read_bytes() == b"whole" and list(tmp_path.iterdir()) == [path]


def test_the_temporary_name_is_hidden_and_keeps_the_ending_a_library_reads(tmp_path: Path):
    tmp = temporary_sibling(tmp_path / "loss.png", ".tmp.png")
    assert tmp.name == ".loss.png.tmp.png" and tmp.parent == tmp_path


# The files written in parts keep their own staging: a dataset's episodes (appended in place),
# a checkpoint's three files, a video's frames and an export's folder.
STAGED_WRITERS = {
    "pvp/atomic.py",
    "pvp/policy/checkpoint.py",
    "pvp/evaluation/video.py",
    "pvp/export/lerobot.py",
}


def _renames(tree: ast.Module) -> list[int]:
    """Lines that rename a file over another: ``os.replace``/``os.rename``, or ``.replace`` or
    ``.rename`` on a name that says it is temporary."""
    lines = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)):
            continue
        func, owner = node.func, node.func.value
        if func.attr not in ("replace", "rename"):
            continue
        on_os = isinstance(owner, ast.Name) and owner.id == "os"
        temporary = "tmp" in ast.unparse(owner).lower() or "temp" in ast.unparse(owner).lower()
        if on_os or temporary:
            lines.append(node.lineno)
    return lines


def test_every_whole_file_write_goes_through_the_atomic_writer() -> None:
    root = Path(__file__).resolve().parents[1]
    found = []
    for package in ("pvp", "teleop", "analysis", "workbench"):
        for path in sorted((root / package).rglob("*.py")):
            name = str(path.relative_to(root))
            if name not in STAGED_WRITERS:
                tree = ast.parse(path.read_text(), filename=name)
                found += [f"{name}:{line}" for line in _renames(tree)]
    assert found == []
