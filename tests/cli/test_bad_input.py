"""Bad input to every sub-command: one line naming the fix, exit code 2, nothing changed.

Each case runs the sub-command through ``workbench.cli.main`` in a folder that already holds
files (a dataset, a junk file, an earlier scene's output) and checks that the error is one
line without a traceback, that every file that existed is byte-identical afterwards, and that
no file was added.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.policy.conftest import write_demos
from tests.processes import spawn
from workbench.cli import main

TEST_NET = "192.0.2.1"  # RFC 5737: an address no machine of ours has


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    """A working folder with a dataset, a junk file and the outputs of earlier runs."""
    write_demos(tmp_path / "data.hdf5", [5, 6])
    (tmp_path / "junk.hdf5").write_bytes(b"not a dataset")
    (tmp_path / "scene").mkdir()
    (tmp_path / "scene" / "overview.png").write_bytes(b"an earlier overview")
    (tmp_path / "abl").mkdir()
    (tmp_path / "abl" / "robustness.md").write_text("an earlier table\n")
    return tmp_path


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def refused(capsys, root: Path, argv: list[str]) -> str:
    """Run ``argv`` in ``root``; assert a clean refusal; return the error line."""
    before = _files(root)
    try:
        code = main([a.replace("{dir}", str(root)) for a in argv])
    except SystemExit as exc:  # argparse's own errors end the parse this way
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert _files(root) == before, "a file was changed, added or removed"
    return err


CASES = {
    # scene
    "scene negative seed": (["scene", "--out", "{dir}/s", "--seed", "-1"], "seed must be"),
    "scene seed 2**64": (["scene", "--out", "{dir}/s", "--seed", str(2**64)], "[0, 4294967295]"),
    "scene 100 slots": (["scene", "--out", "{dir}/s", "--slots", "100"], "at most 23 slots"),
    "scene slots on the table": (
        ["scene", "--task", "table", "--slots", "3", "--out", "{dir}/s"],
        "has no rack",
    ),
    "scene over an earlier scene": (["scene", "--out", "{dir}/scene"], "pass --force"),
    "scene seed not a number": (["scene", "--out", "{dir}/s", "--seed", "x"], "invalid int"),
    # collect
    "collect empty query": (
        ["collect", "--out", "{dir}/c.hdf5", "--query", ""],
        "argument --query: is empty",
    ),
    "collect the table's plate": (
        ["collect", "--task", "table", "--query", "plate", "--out", "{dir}/c.hdf5"],
        "never picked up",
    ),
    "collect the coaster": (
        ["collect", "--task", "table", "--query", "coaster", "--out", "{dir}/c.hdf5"],
        "name what to pick up: bowl, cup",
    ),
    "collect the dinner plate": (
        ["collect", "--task", "table", "--query", "dinner plate", "--out", "{dir}/c.hdf5"],
        "dinner_plate",
    ),
    "collect seed 2**64": (["collect", "--out", "{dir}/c.hdf5", "--seed", str(2**64)], "seed"),
    "collect negative seed": (["collect", "--out", "{dir}/c.hdf5", "--seed", "-1"], "seed"),
    "collect port 0": (
        ["collect", "--out", "{dir}/c.hdf5", "--view", "--port", "0"],
        "--port must be in 1..65535",
    ),
    "collect port 99999": (
        ["collect", "--out", "{dir}/c.hdf5", "--view", "--port", "99999"],
        "--port must be in 1..65535",
    ),
    "collect unknown host": (
        ["collect", "--out", "{dir}/c.hdf5", "--view", "--host", "no-such-host.invalid"],
        "cannot be resolved",
    ),
    "collect host of another machine": (
        ["collect", "--out", "{dir}/c.hdf5", "--view", "--host", TEST_NET],
        "not an address of this machine",
    ),
    "collect over a file": (["collect", "--out", "{dir}/junk.hdf5"], "pass --resume"),
    "collect resume of junk": (["collect", "--out", "{dir}/junk.hdf5", "--resume"], "not a pvp"),
    "collect no episodes": (["collect", "--out", "{dir}/c.hdf5", "--episodes", "0"], "positive"),
    "collect unknown option": (["collect", "--out", "{dir}/c.hdf5", "--fast"], "unrecognized"),
    "collect unknown depth model": (
        ["collect", "--out", "{dir}/c.hdf5", "--depth-model", "lidar"],
        "argument --depth-model: invalid choice: 'lidar'",
    ),
    # --episodes 0 would be refused after parsing: the choice is refused first.
    "collect depth model named gaussian": (
        ["collect", "--out", "{dir}/c.hdf5", "--episodes", "0", "--depth-model", "gaussian"],
        "argument --depth-model: invalid choice: 'gaussian'",
    ),
    # info
    "info of junk": (["info", "{dir}/junk.hdf5"], "not a pvp-workbench dataset"),
    "info of nothing": (["info", "{dir}/none.hdf5"], "no such file"),
    # ablate
    "ablate empty query": (["ablate", "robustness", "--out", "{dir}/a", "--query", ""], "--query"),
    "ablate over an earlier table": (["ablate", "robustness", "--out", "{dir}/abl"], "--force"),
    "ablate seed 2**64": (
        ["ablate", "robustness", "--out", "{dir}/a", "--seed", str(2**64)],
        "seed",
    ),
    "ablate no study": (["ablate"], "required"),
    "ablate unknown depth model": (
        ["ablate", "robustness", "--out", "{dir}/a", "--depth-model", "Stereo"],
        "argument --depth-model: invalid choice: 'Stereo'",
    ),
    # teach
    "teach simulated negative seed": (
        ["teach", "--simulated", "--out", "{dir}/t.hdf5", "--seed", "-1"],
        "seed must be an integer in [0, 4294967295]",
    ),
    "teach simulated seed 2**64": (
        ["teach", "--simulated", "--out", "{dir}/t.hdf5", "--seed", str(2**64)],
        "seed must be",
    ),
    "teach simulated no episodes": (
        ["teach", "--simulated", "--out", "{dir}/t.hdf5", "--episodes", "0"],
        "--episodes must be a positive integer",
    ),
    "teach simulated no workers": (
        ["teach", "--simulated", "--out", "{dir}/t.hdf5", "--workers", "0"],
        "--workers must be",
    ),
    "teach simulated unreachable ray": (
        ["teach", "--simulated", "--out", "{dir}/t.hdf5", "--ray", "127.0.0.1:1"],
        "Ray",
    ),
    "collect no workers": (["collect", "--out", "{dir}/c.hdf5", "--workers", "0"], "--workers"),
    "collect unreachable ray": (
        ["collect", "--out", "{dir}/c.hdf5", "--ray", "127.0.0.1:1"],
        "Ray",
    ),
    "teach port 0": (["teach", "--out", "{dir}/t.hdf5", "--port", "0"], "--port must be"),
    "teach unknown host": (
        ["teach", "--out", "{dir}/t.hdf5", "--host", "no-such-host.invalid"],
        "cannot be resolved",
    ),
    "teach host of another machine": (
        ["teach", "--out", "{dir}/t.hdf5", "--host", TEST_NET],
        "not an address of this machine",
    ),
    "teach over a dataset": (["teach", "--out", "{dir}/data.hdf5"], "pass --resume"),
    # train
    "train negative seed": (
        ["train", "--data", "{dir}/data.hdf5", "--demos", "1", "--out", "{dir}/r", "--seed", "-1"],
        "seed must be",
    ),
    "train too many demos": (
        ["train", "--data", "{dir}/data.hdf5", "--demos", "9", "--out", "{dir}/r"],
        "more than",
    ),
    "train on junk": (
        ["train", "--data", "{dir}/junk.hdf5", "--demos", "1", "--out", "{dir}/r"],
        "not a pvp-workbench dataset",
    ),
    # eval
    "eval without a policy": (["eval", "--ckpt", "{dir}/scene"], "holds no policy"),
    "eval horizon 0": (["eval", "--ckpt", "{dir}/scene", "--horizon", "0"], "--horizon"),
}


# The rack variant and coverage options, refused alike by every sub-command that takes them.
VARIANT_COMMANDS = {
    "scene": ["scene", "--out", "{dir}/s"],
    "collect": ["collect", "--out", "{dir}/c.hdf5"],
    "ablate": ["ablate", "robustness", "--out", "{dir}/a"],
    "teach": ["teach", "--simulated", "--out", "{dir}/t.hdf5"],
}
VARIANT_CASES = {
    "pitch too narrow": (["--pitch", "0.02"], "the smallest pitch that fits it is 0.025 m"),
    "pitch negative": (["--pitch", "-0.04"], "--pitch must be a positive distance"),
    "pitch not a number": (["--pitch", "wide"], "invalid float value"),
    "slots zero": (["--slots", "0"], "--slots must be a positive integer"),
    "slots beyond reach": (["--slots", "30"], "use at most 23 slots"),
    "more plates than slots": (
        ["--slots", "4", *["--plate", "0.2:0.3"] * 5],
        "5 plates do not fit in 4 slots",
    ),
    "plate without a mass": (["--plate", "0.22"], "is not DIAMETER:MASS"),
    "plate of words": (["--plate", "big:heavy"], "is not DIAMETER:MASS"),
    "plate not finite": (["--plate", "nan:0.3"], "is not DIAMETER:MASS"),
    "plate too large": (["--plate", "0.5:0.3"], "plate_1: diameter must be in [0.12, 0.30]"),
    "plate massless": (["--plate", "0.22:0"], "plate_1: mass must be positive"),
    "rack options on the table": (
        ["--task", "table", "--pitch", "0.05"],
        "--pitch set the dish rack; --task table has no rack",
    ),
}
COVERAGE_CASES = {
    "unknown schedule": (["--schedule", "easy"], "invalid choice: 'easy'"),
    "negative shuffle": (["--shuffle-every", "-2"], "--shuffle-every must be a whole number"),
    "shuffle not a number": (["--shuffle-every", "often"], "invalid int value"),
}
for command, argv in VARIANT_COMMANDS.items():
    for name, (options, message) in VARIANT_CASES.items():
        if command == "teach" and "--task" in options:
            options = ["--pitch", "0.05", "--task", "table"]  # teach has the rack task only
            message = "invalid choice: 'table'"
        CASES[f"{command} {name}"] = ([*argv, *options], message)
    if command != "scene":
        for name, (options, message) in COVERAGE_CASES.items():
            CASES[f"{command} {name}"] = ([*argv, *options], message)
CASES["teach schedule without --simulated"] = (
    ["teach", "--out", "{dir}/t.hdf5", "--schedule", "best"],
    "add --simulated",
)
CASES["collect shuffle on the table"] = (
    ["collect", "--task", "table", "--shuffle-every", "4", "--out", "{dir}/c.hdf5"],
    "--task table has no rack",
)
for name, argv in {
    "teach": ["teach"],
    "teach --simulated": ["teach", "--simulated", "--episodes", "1"],
    "collect": ["collect", "--episodes", "1"],
}.items():
    CASES[f"{name} out not hdf5"] = ([*argv, "--out", "{dir}/x.txt"], "is not an HDF5 file name")


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_one_line_exit_2_and_changes_nothing(folder, capsys, case) -> None:
    argv, message = CASES[case]
    assert message in refused(capsys, folder, argv)


def test_info_of_a_file_that_is_not_a_dataset_prints_only_the_error(folder, capsys) -> None:
    """info printed the file's name on stdout before finding it was not a dataset."""
    assert main(["info", str(folder / "junk.hdf5")]) == 2
    assert capsys.readouterr().out == ""


def test_a_taken_port_is_named_as_taken(folder, capsys) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        err = refused(capsys, folder, ["teach", "--out", "{dir}/t.hdf5", "--port", port])
    assert "already in use" in err


@pytest.fixture
def held(folder: Path) -> Iterator[Path]:
    """``data.hdf5`` held open for writing by another process (HDF5's file lock)."""
    path = folder / "data.hdf5"
    script = textwrap.dedent(
        f"""
        import sys, h5py
        f = h5py.File({str(path)!r}, "a")
        print("holding", flush=True)
        sys.stdin.read()
        """
    )
    proc = spawn(
        [sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "holding"
        yield path
    finally:
        proc.communicate(timeout=30)


@pytest.mark.parametrize(
    "argv",
    [
        ["info", "{dir}/data.hdf5"],
        ["train", "--data", "{dir}/data.hdf5", "--demos", "1", "--out", "{dir}/r"],
    ],
)
def test_a_file_held_by_another_process_is_reported_as_held(held, capsys, argv) -> None:
    err = refused(capsys, held.parent, argv)
    assert "held open by another process" in err and "not a pvp-workbench dataset" not in err


def test_resuming_a_held_file_is_reported_as_held(held, capsys) -> None:
    err = refused(
        capsys, held.parent, ["teach", "--simulated", "--out", "{dir}/data.hdf5", "--resume"]
    )
    assert "held open by another process" in err


def test_help_gives_the_real_default_of_slots(capsys) -> None:
    from pvp.sim.config import DishRackConfig

    with pytest.raises(SystemExit):
        main(["scene", "--help"])
    assert f"default {DishRackConfig().num_slots})" in " ".join(capsys.readouterr().out.split())


def test_the_command_line_starts_without_torch() -> None:
    """Every command used to import torch (3 s) to list eval's --mode choices."""
    code = "import sys, workbench.cli; print('torch' in sys.modules)"
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=Path.cwd()
    )
    assert proc.stdout.strip() == "False"
