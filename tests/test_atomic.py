"""The one atomic writer: a file is replaced whole or left as it was, with no litter."""

from __future__ import annotations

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
