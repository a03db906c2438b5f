"""LeRobot's own ``LeRobotDataset`` reads the export back: episodes, frames, features, each
frame's numbers and camera image, the task text, and four stacked frames as the policy sees
them.

Skipped where lerobot cannot be imported. Every lerobot release caps torch below this
project's CPU build, and PyPI's torchvision (which lerobot imports) is built for CUDA torch,
so it runs in an environment of lerobot's own choosing: ``pip install lerobot pytest`` in a
fresh virtual environment, then ``PYTHONPATH=. that-env/bin/python -m pytest`` on this file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pvp.dataset import open_dataset
from pvp.export.lerobot import STATE_KEY, VIDEO_KEY, LeRobotExportConfig, export_lerobot

from .conftest import LENGTHS, PLACED, QUERY

try:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
except (ImportError, RuntimeError) as exc:  # torchvision's CUDA ops fail on CPU torch
    pytest.skip(f"lerobot cannot be imported here: {exc}", allow_module_level=True)


@pytest.fixture
def exported(dataset: Path, tmp_path: Path, monkeypatch) -> Path:
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")  # a local folder: nothing to fetch
    export_lerobot(dataset, tmp_path / "lerobot", LeRobotExportConfig(max_file_frames=16))
    return tmp_path / "lerobot"


def test_the_loader_reads_every_episode_frame_and_feature(exported: Path, dataset: Path):
    loaded = LeRobotDataset("pvp-workbench/export", root=exported, video_backend="pyav")
    assert loaded.num_episodes == len(LENGTHS) and loaded.num_frames == sum(LENGTHS)
    assert loaded.fps == 5
    assert {"action", STATE_KEY, VIDEO_KEY, "observation.target_pose"} <= set(loaded.features)
    assert list(loaded.meta.tasks.index) == [QUERY]
    reader = open_dataset(dataset)
    index = 0
    for k, i in enumerate(reader.indices):
        ep = reader.episode(i)
        for step in range(ep.num_samples):
            item = loaded[index]
            assert (int(item["episode_index"]), int(item["frame_index"])) == (k, step)
            assert item["task"] == QUERY
            np.testing.assert_allclose(item["action"].numpy(), ep.actions[step], atol=1e-6)
            state = np.concatenate([ep.obs["ee_pose"][step], ep.obs["gripper"][step]])
            np.testing.assert_allclose(item[STATE_KEY].numpy(), state, atol=1e-6)
            image = item[VIDEO_KEY].numpy()  # (3, 128, 128) in [0, 1]
            stored = ep.obs["wrist_rgb"][step].transpose(2, 0, 1) / 255.0
            assert np.abs(image - stored).mean() < 8 / 255  # the video is lossy
            index += 1


def test_placed_episodes_load_alone_and_frames_stack_as_the_policy_sees_them(exported: Path):
    placed = [k for k, ok in enumerate(PLACED) if ok]
    stacked = LeRobotDataset(
        "pvp-workbench/export",
        root=exported,
        episodes=placed,
        delta_timestamps={VIDEO_KEY: [-0.6, -0.4, -0.2, 0.0]},
        video_backend="pyav",
    )
    assert stacked.num_frames == sum(LENGTHS[k] for k in placed)
    first, later = stacked[0], stacked[3]
    assert tuple(first[VIDEO_KEY].shape) == (4, 3, 128, 128)
    # Before the episode's start the first frame repeats, and is marked as padding.
    assert first[f"{VIDEO_KEY}_is_pad"].tolist() == [True, True, True, False]
    assert later[f"{VIDEO_KEY}_is_pad"].tolist() == [False] * 4
    np.testing.assert_allclose(first[VIDEO_KEY][0].numpy(), first[VIDEO_KEY][3].numpy())
