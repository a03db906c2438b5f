"""Training on several files and on corrections: expert marks, segments, one world per run."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np
import pytest

from pvp.dataset import DatasetMeta, DatasetWriter, EpisodeData, open_dataset
from pvp.errors import ConfigError, DatasetError
from pvp.policy.checkpoint import RunSpec, read_meta
from pvp.policy.config import preset
from pvp.policy.data import build_demo_set, read_demos, select_demos
from pvp.policy.sources import DataPart, parse_data_option, read_parts
from pvp.policy.train import train_policy

from .conftest import STATE_DIM, frames_for, write_demos

SCENE = {"task": "dishrack", "rack": {"num_slots": 10}, "camera": {"depth_model": "stereo"}}


def write_corrections(
    path: Path, takeovers: list[int], length: int = 7, policy_scale: float = 1.0, seed: int = 0
) -> Path:
    """Corrections as the ``correct`` command stores them: ``obs/expert`` (T, 1) bool and a
    ``takeover_step`` (-1: the policy finished alone). The policy's actions before the takeover
    are scaled by ``policy_scale``; the frames and the corrector's actions do not depend on it."""
    rng = np.random.default_rng(seed)
    config = {"scene": SCENE, "rate_hz": 5.0}
    meta = DatasetMeta("correction", "simulated", "dishrack", False, seed, config)
    with DatasetWriter(path, meta) as writer:
        for takeover in takeovers:
            values = rng.uniform(0.0, 1.0, length)
            actions = np.outer(values - 0.5, [0.02, -0.01, -0.015, 0.02, -0.03, 0.05, 0.0])
            actions[:, 6] = (values > 0.3).astype(float)
            expert = np.zeros((length, 1), dtype=bool)
            if takeover >= 0:
                expert[takeover:] = True
            actions[~expert[:, 0]] *= policy_scale
            obs = {
                "wrist_rgb": frames_for(values, rng),
                "ee_pose": np.tile([0.4, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], (length, 1)),
                "gripper": np.ones((length, 1)),
                "expert": expert,
            }
            attrs = {"placed": True, "takeover_step": takeover}
            writer.add_episode(EpisodeData(actions, np.zeros((length, STATE_DIM)), obs, attrs))
    return path


def pvp_file(path: Path, lengths=(6, 5, 7, 6, 5, 6), config=None, task="dishrack") -> Path:
    config = {"scene": SCENE, "reversal": {"dt": 0.2}} if config is None else config
    meta = DatasetMeta("pvp", "none", task, False, 0, config)
    return write_demos(path, list(lengths), meta=meta)


def spec_of(parts, segment="expert", **train) -> RunSpec:
    p = preset("ci", "gaussian")
    settings = dict(steps=20, val_demos=0, shift=0) | train
    return RunSpec(
        tuple(parts), "ci", p.network, dataclasses.replace(p.train, **settings), False, segment
    )


def test_corrections_store_their_expert_marks_and_takeover_step(tmp_path):
    path = write_corrections(tmp_path / "c.hdf5", [3, -1, 0])
    reader = open_dataset(path)
    assert reader.meta.source == "correction" and reader.meta.teacher == "simulated"
    assert reader.takeover_steps == (3, -1, 0)
    marks = reader.episode(0).obs["expert"]
    assert marks.shape == (7, 1) and marks.dtype == np.bool_
    assert marks[:, 0].tolist() == [False] * 3 + [True] * 4
    # A demo of another source has no takeover: it is the expert's from its first step.
    assert open_dataset(pvp_file(tmp_path / "p.hdf5")).takeover_steps == (0,) * 6


def test_a_correction_names_a_person_or_the_simulated_corrector():
    DatasetMeta("correction", "human", "dishrack", False, 0, {})
    DatasetMeta("correction", "simulated", "dishrack", False, 0, {})
    with pytest.raises(DatasetError, match="human"):
        DatasetMeta("correction", "none", "dishrack", False, 0, {})


def test_expert_marks_that_are_not_one_bool_per_step_are_refused():
    obs = {
        "wrist_rgb": np.zeros((4, 128, 128, 3), np.uint8),
        "ee_pose": np.zeros((4, 7)),
        "gripper": np.zeros((4, 1)),
    }
    for bad in (np.ones((4, 1)), np.ones(4, dtype=bool)):
        with pytest.raises(DatasetError, match="obs/expert must be bool of shape"):
            EpisodeData(np.zeros((4, 7)), np.zeros((4, 2)), obs | {"expert": bad})


def test_the_expert_segment_samples_expert_steps_and_masks_the_policys_actions(tmp_path):
    reader = open_dataset(write_corrections(tmp_path / "c.hdf5", [3, 5]))
    demos = read_demos(reader, (0, 1), hashlib.sha256())
    expert, _ = build_demo_set(demos, 32, 4, 0, chunk=3, segment="expert")
    every, _ = build_demo_set(demos, 32, 4, 0, chunk=3, segment="all")
    assert expert.rows.tolist() == [3, 4, 5, 6, 12, 13]  # demo 1 starts at row 7
    assert every.rows.tolist() == list(range(14))
    # Each expert step's chunk keeps its own and later expert actions, up to the episode end.
    assert expert.chunk_mask[expert.rows].tolist() == [
        [1, 1, 1],
        [1, 1, 1],
        [1, 1, 0],
        [1, 0, 0],
        [1, 1, 0],
        [1, 0, 0],
    ]
    # The first expert step still sees the policy's frames before it.
    assert expert.stack[3].tolist() == [0, 1, 2, 3]


def test_only_the_expert_segment_shapes_the_policy(tmp_path):
    """Files that differ only in the policy's actions before the takeover train the same
    weights on the expert segment, and different ones on all of it."""
    a = write_corrections(tmp_path / "a.hdf5", [2, 3, 4], policy_scale=1.0)
    b = write_corrections(tmp_path / "b.hdf5", [2, 3, 4], policy_scale=-3.0)
    runs = {
        (name, segment): train_policy(
            spec_of([DataPart(str(path), 3)], segment), tmp_path / f"{name}-{segment}", device="cpu"
        ).meta
        for name, path in (("a", a), ("b", b))
        for segment in ("expert", "all")
    }
    assert runs["a", "expert"].weights_sha256 == runs["b", "expert"].weights_sha256
    assert runs["a", "all"].weights_sha256 != runs["b", "all"].weights_sha256
    assert runs["a", "expert"].spec.segment == "expert"


def test_rollouts_nobody_took_over_are_not_expert_demos(tmp_path):
    reader = open_dataset(write_corrections(tmp_path / "c.hdf5", [2, -1, 4, -1, 1]))
    assert select_demos(reader, 3, 0, expert_only=True).train == (0, 2, 4)
    assert select_demos(reader, 3, 0).train == (0, 1, 2)
    with pytest.raises(DatasetError, match="rollouts nobody took over"):
        select_demos(reader, 4, 0, expert_only=True)


def test_a_run_on_two_files_records_each_files_count_and_digest(tmp_path):
    pvp = pvp_file(tmp_path / "pvp.hdf5")
    corrections = write_corrections(tmp_path / "c.hdf5", [2, 3, -1, 4])
    spec = spec_of([DataPart(str(pvp), 4), DataPart(str(corrections), 3)], val_demos=1)
    meta = train_policy(spec, tmp_path / "run", device="cpu").meta
    assert read_meta(tmp_path / "run").to_json() == meta.to_json()
    first, second = meta.data
    assert (first.path, first.demos, first.source) == (str(pvp.resolve()), 4, "pvp")
    assert (second.path, second.demos, second.source) == (
        str(corrections.resolve()),
        3,
        "correction",
    )
    assert first.selection.val == (4,) and second.selection.val == ()  # the first file's
    assert second.selection.train == (0, 1, 3)
    assert meta.train_demos == 7 and meta.spec.demos == 7
    alone = read_parts([DataPart(str(corrections), 3)], 0, segment="expert")
    assert second.sha256 == alone.demos_sha256
    assert meta.spec.demos_sha256 not in (first.sha256, second.sha256)
    assert meta.scene == SCENE and meta.task == "dishrack"


@pytest.mark.parametrize(
    ("config", "task", "words"),
    [
        ({"scene": SCENE, "rate_hz": 5.0}, "table", "different tasks"),
        (
            {"scene": SCENE | {"rack": {"num_slots": 6}}, "rate_hz": 5.0},
            "dishrack",
            "different scenes (rack.num_slots: 10 vs 6)",
        ),
        ({"scene": SCENE, "rate_hz": 10.0}, "dishrack", "different rates (5 Hz, 10 Hz)"),
    ],
)
def test_files_of_different_worlds_are_refused_in_one_line(tmp_path, config, task, words):
    corrections = write_corrections(tmp_path / "c.hdf5", [2, 3])
    other = pvp_file(tmp_path / "other.hdf5", config=config, task=task)
    with pytest.raises(DatasetError) as info:
        read_parts([DataPart(str(corrections), 2), DataPart(str(other), 2)], 0)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_the_scene_cameras_sensing_errors_do_not_part_two_files(tmp_path):
    corrections = write_corrections(tmp_path / "c.hdf5", [2, 3])
    ideal = SCENE | {"camera": {"depth_model": "ideal"}}
    other = pvp_file(tmp_path / "other.hdf5", config={"scene": ideal, "reversal": {"dt": 0.2}})
    read = read_parts([DataPart(str(corrections), 2), DataPart(str(other), 2)], 0)
    assert len(read.train) == 4


def test_the_data_option_takes_a_count_per_file(tmp_path):
    assert parse_data_option("a.hdf5:16", None) == DataPart("a.hdf5", 16)
    assert parse_data_option("a.hdf5", 8) == DataPart("a.hdf5", 8)
    assert parse_data_option("runs:x/a.hdf5", 8) == DataPart("runs:x/a.hdf5", 8)
    with pytest.raises(ConfigError, match="needs a count"):
        parse_data_option("a.hdf5", None)
    with pytest.raises(ConfigError, match="given twice"):
        read_parts([DataPart("a.hdf5", 1), DataPart("a.hdf5", 2)], 0)
