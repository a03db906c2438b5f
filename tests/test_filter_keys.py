"""robomimic filter keys: what ``mask/`` holds after writes, appends, resumes and collection."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from analysis.settings import DEFAULT_SCALES
from pvp import filter_keys
from pvp.dataset import DatasetMeta, DatasetWriter, EpisodeData, open_dataset
from pvp.errors import DatasetError
from pvp.policy.data import select_demos
from workbench.cli import main

META = DatasetMeta("pvp", "none", "dishrack", False, 3, {"reversal": {"dt": 0.2}})


def _episode(i: int, placed: bool) -> EpisodeData:
    t = 3 + i % 3
    obs = {
        "wrist_rgb": np.full((t, 128, 128, 3), i, dtype=np.uint8),
        "ee_pose": np.tile([0.4, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], (t, 1)),
        "gripper": np.ones((t, 1)),
    }
    return EpisodeData(np.full((t, 7), 0.01 * i), np.zeros((t, 4)), obs, {"placed": placed})


def _append(path: Path, placed: list[bool], resume: bool = False) -> DatasetWriter:
    with DatasetWriter(path, META, resume=resume) as writer:
        start = writer.next_index
        for k, flag in enumerate(placed):
            writer.add_episode(_episode(start + k, flag))
    return writer


def _masks(path: Path) -> dict[str, list[str]]:
    """The stored keys as robomimic reads them: byte strings, decoded."""
    with h5py.File(path, "r") as f:
        if "mask" not in f:
            return {}
        for key in f["mask"]:
            assert f["mask"][key].dtype.kind == "S", key
        return {key: [s.decode() for s in f["mask"][key][()]] for key in f["mask"]}


def _names(*indices: int) -> list[str]:
    return [f"demo_{i}" for i in indices]


def test_the_writer_keeps_the_first_placed_demos_and_a_placed_key(tmp_path):
    path = tmp_path / "d.hdf5"
    _append(path, [True, False, True, True, True, False, True])
    assert _masks(path) == {
        "2_demos": _names(0, 2),
        "4_demos": _names(0, 2, 3, 4),
        "placed": _names(0, 2, 3, 4, 6),
    }


def test_appending_after_a_resume_grows_placed_and_adds_only_the_next_size(tmp_path):
    path = tmp_path / "d.hdf5"
    _append(path, [True, False, True, True, True])
    with h5py.File(path, "r") as f:
        where = {key: f["mask"][key].id.get_offset() for key in ("2_demos", "4_demos")}
    _append(path, [True, True, False, True, True], resume=True)
    masks = _masks(path)
    assert masks["8_demos"] == _names(0, 2, 3, 4, 5, 6, 8, 9)
    assert masks["placed"] == masks["8_demos"]
    assert masks["4_demos"] == _names(0, 2, 3, 4)
    with h5py.File(path, "r") as f:  # unchanged keys are not rewritten
        assert {key: f["mask"][key].id.get_offset() for key in where} == where


def test_a_resume_drops_what_names_a_demo_left_incomplete(tmp_path):
    path = tmp_path / "d.hdf5"
    _append(path, [True, True, True, True])
    with h5py.File(path, "r+") as f:  # as a crash between the demo and its last attribute
        f["data/demo_3"].attrs["complete"] = False
    with DatasetWriter(path, META, resume=True) as writer:
        assert writer.episodes == 3
    assert _masks(path) == {"2_demos": _names(0, 1), "placed": _names(0, 1, 2)}


def test_a_key_of_another_size_is_kept_right_on_append(tmp_path):
    path = tmp_path / "d.hdf5"
    _append(path, [True, False, True, True])
    with DatasetWriter(path, META, resume=True) as writer:
        writer.write_masks([3])
        with pytest.raises(DatasetError, match=r"\[1, 3\] \(the placed demos"):
            writer.write_masks([4])
    assert _masks(path)["3_demos"] == _names(0, 2, 3)
    with h5py.File(path, "r+") as f:  # a key gone wrong (written by another tool)
        del f["mask/3_demos"]
        f["mask/3_demos"] = np.array([b"demo_1", b"demo_2", b"demo_3"], dtype="S")
    _append(path, [True], resume=True)
    assert _masks(path)["3_demos"] == _names(0, 2, 3)


def test_a_file_without_placed_demos_has_no_keys(tmp_path):
    path = tmp_path / "d.hdf5"
    _append(path, [False, False, False])
    assert _masks(path) == {}


def test_every_preset_size_and_the_noise_ablation_get_a_key():
    preset_sizes = {n for scale in DEFAULT_SCALES.values() for n in scale.sizes}
    assert preset_sizes | {128} <= set(filter_keys.study_sizes(128))
    assert filter_keys.study_sizes(1) == ()
    assert filter_keys.study_sizes(127)[-1] == 64


def test_training_reads_the_same_demos_with_or_without_the_keys(tmp_path):
    path = tmp_path / "d.hdf5"
    _append(path, [True, False, True, True, False, True, True, True, True, False])
    keyed = open_dataset(path)
    assert set(keyed.masks) == {"2_demos", "4_demos", "placed"}
    with h5py.File(path, "r+") as f:
        del f["mask"]
    plain = open_dataset(path)
    for n in (2, 3, 4):
        with_keys, without = select_demos(keyed, n, 2), select_demos(plain, n, 2)
        assert (with_keys.train, with_keys.val) == (without.train, without.val)
    assert select_demos(keyed, 4, 2).source == "mask/4_demos"


@pytest.mark.slow
def test_collect_writes_the_keys_and_a_resume_keeps_them(tmp_path, capsys):
    out = tmp_path / "pvp.hdf5"
    assert main(["collect", "--episodes", "2", "--out", str(out), "--workers", "1"]) == 0
    first = open_dataset(out)
    assert first.masks["placed"] == tuple(
        f"demo_{i}" for i, p in zip(first.indices, first.placed, strict=True) if p
    )
    assert (
        main(["collect", "--episodes", "4", "--out", str(out), "--resume", "--workers", "1"]) == 0
    )
    reader = open_dataset(out)
    placed = [f"demo_{i}" for i, p in zip(reader.indices, reader.placed, strict=True) if p]
    assert len(placed) >= 2
    wanted = filter_keys.wanted_keys(placed, ())
    assert _masks(out) == {key: list(names) for key, names in wanted.items()}  # nothing stale
    assert _masks(out)["2_demos"] == placed[:2]
