"""One source for where the browser views are served: every command and tab takes it from there."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from workbench.address import VIEW_HOST, VIEW_PORT
from workbench.cli import build_parser

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    "argv",
    [
        ["teach", "--out", "x.hdf5"],
        ["correct", "--out", "x.hdf5", "--ckpt", "r"],
        ["collect", "--out", "x.hdf5", "--episodes", "1"],
    ],
)
def test_every_view_command_serves_the_one_default_address(argv: list[str]) -> None:
    args, _ = build_parser().parse_known_args(argv)
    assert (args.host, args.port) == (VIEW_HOST, VIEW_PORT)


def test_the_default_port_is_written_in_one_place() -> None:
    found = []
    for package in ("pvp", "teleop", "analysis", "workbench"):
        for path in sorted((ROOT / package).rglob("*.py")):
            if path == ROOT / "workbench" / "address.py":
                continue
            for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
                if isinstance(node, ast.Constant) and node.value in (VIEW_PORT, str(VIEW_PORT)):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert found == []
