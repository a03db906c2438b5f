"""Bad input to ``compare`` and ``ablate noise``: one line, exit code 2, nothing written.

Each case runs the real command line; the files that were there before (given datasets, an
earlier report) must come out byte for byte the same, and nothing new may appear.
"""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest

from analysis.settings import compare_settings
from pvp.collection.config import CollectionConfig
from pvp.dataset import DatasetMeta
from pvp.sim.config import DishRackConfig, SceneConfig
from tests.policy.conftest import write_demos
from workbench.cli import main


@pytest.fixture(scope="module")
def given(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("given")
    return {
        "pvp": write_demos(folder / "pvp.hdf5", [5] * 6, source="pvp"),
        "kin": write_demos(folder / "kin.hdf5", [5] * 6, source="kinesthetic"),
        "six": write_demos(folder / "six.hdf5", [5] * 6, meta=_six_slot_meta()),
    }


def _six_slot_meta() -> DatasetMeta:
    """A PvP file's settings, collected on a 6-slot rack."""
    scene = SceneConfig(task="dishrack", rack=DishRackConfig(num_slots=6))
    config = CollectionConfig(task="dishrack", scene=scene).to_json_dict()
    return DatasetMeta("pvp", "none", "dishrack", True, 0, config)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _snapshot(*folders: Path) -> dict[Path, bytes]:
    return {p: p.read_bytes() for f in folders for p in sorted(f.rglob("*")) if p.is_file()}


def _other_report(out: Path) -> None:
    out.mkdir(parents=True)
    other = compare_settings(sizes=(2,), seeds=1, rollouts=1, preset="ci")
    (out / "study.json").write_text(json.dumps(other.to_json()))
    (out / "report.md").write_text("# an earlier report\n")


CASES = {
    "sizes not integers": (["--sizes", "0,abc"], "comma-separated positive integers"),
    "negative size": (["--sizes=-4"], "positive integers"),
    "repeated size": (["--sizes", "2,4,2"], "lists 2 twice"),
    "larger than the file": (["--sizes", "8", "@pvp", "@kin"], "fewer than the largest size 8"),
    "pvp file of kinesthetic demos": (["--pvp", "@kin!"], "holds kinesthetic demos, not pvp"),
    "kinesthetic file of pvp demos": (
        ["--kinesthetic", "@pvp!"],
        "holds pvp demos, not kinesthetic",
    ),
    "report of other settings": (["--sizes", "4", "@other"], "holds a report made with other"),
    "unwritable folder": (["@blocked"], "is a file, not a folder"),
    "no cluster answers": (["--sizes", "2", "@pvp", "@kin", "@ray"], "no Ray cluster answers"),
    "no workers": (["--sizes", "2", "@pvp", "@kin", "--workers", "0"], "--workers"),
    "more than a collection makes": (["--sizes", "100000"], "more than a collection holds"),
    "seed out of range": (["--sizes", "2", "--seed", "4294967296"], "--seed must be an integer"),
    "sizes out of order": (["--sizes", "4,2", "@pvp", "@kin"], "give --sizes 2,4"),
    "pvp file of another scene": (
        ["--sizes", "2", "--pvp", "@six!", "@kin"],
        "another scene than the study's default dishrack scene (rack.num_slots: 10 vs 6",
    ),
}


def _argv(args: list[str], given: dict[str, Path], out: Path) -> list[str]:
    argv = ["compare", "--preset", "ci", "--seeds", "1", "--rollouts", "1"]
    for arg in args:
        if arg == "@pvp":
            argv += ["--pvp", str(given["pvp"])]
        elif arg == "@kin":
            argv += ["--kinesthetic", str(given["kin"])]
        elif arg in ("@kin!", "@pvp!", "@six!"):
            argv += [str(given[arg[1:-1]])]
        elif arg == "@other":
            _other_report(out)
        elif arg == "@blocked":
            out.parent.mkdir(exist_ok=True)
            out.parent.joinpath("file").write_text("not a folder")
            out = out.parent / "file" / "report"
        elif arg == "@ray":
            argv += ["--ray", f"127.0.0.1:{_closed_port()}"]
        else:
            argv.append(arg)
    return [*argv, "--out", str(out)]


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_one_line_exit_2_and_nothing_changes(case, given, tmp_path, capsys):
    args, message = CASES[case]
    argv = _argv(args, given, tmp_path / "work" / "report")
    before = _snapshot(tmp_path, given["pvp"].parent)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err, err
    assert "\n" not in err and "Traceback" not in err
    assert _snapshot(tmp_path, given["pvp"].parent) == before


def test_ablate_noise_refuses_bad_demos_and_seeds(tmp_path, capsys):
    for args, message in (
        (["--demos", "0"], "--demos"),
        (["--seeds", "0"], "--seeds"),
        (["--demos", "100000"], "more than a collection holds"),
        (["--seed", "4294967296"], "--seed must be an integer"),
    ):
        out = tmp_path / "noise"
        assert main(["ablate", "noise", "--preset", "ci", *args, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err
        assert not out.exists()
