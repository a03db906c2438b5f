"""Small datasets written through the real writer, for loader and training tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pvp.dataset import DatasetMeta, DatasetWriter, EpisodeData
from pvp.policy.config import DEFAULT_HEAD

STATE_DIM = 5


def frames_for(values: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(T, 128, 128, 3) frames whose pattern encodes each step's value in [0, 1]: a bright
    square whose position moves with the value, on textured noise."""
    t = len(values)
    frames = rng.integers(0, 60, size=(t, 128, 128, 3), dtype=np.uint8)
    for k, v in enumerate(values):
        x = int(8 + v * 80)
        frames[k, 40:80, x : x + 32] = 230
    return frames


def write_demos(
    path: Path, lengths: list[int], seed: int = 0, source: str = "pvp", placed=None, meta=None
) -> Path:
    """A dataset of demos whose actions are a function of what their frames show (``meta``:
    the file's settings, by default a test's own)."""
    rng = np.random.default_rng(seed)
    teacher = "none" if source == "pvp" else "simulated"
    meta = meta or DatasetMeta(source, teacher, "dishrack", False, seed, {"test": True})
    writer = DatasetWriter(path, meta)
    for i, t in enumerate(lengths):
        values = rng.uniform(0.0, 1.0, t)
        # Every dimension varies, as in real demos; each follows the frame's value.
        actions = np.outer(values - 0.5, [0.02, -0.01, -0.015, 0.02, -0.03, 0.05, 0.0])
        actions[:, 6] = (values > 0.3).astype(float)
        obs = {
            "wrist_rgb": frames_for(values, rng),
            "ee_pose": np.tile([0.4, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], (t, 1)),
            "gripper": np.ones((t, 1)),
        }
        attrs = {"placed": True if placed is None else bool(placed[i])}
        writer.add_episode(EpisodeData(actions, np.zeros((t, STATE_DIM)), obs, attrs))
    return path


@pytest.fixture
def small_dataset(tmp_path: Path) -> Path:
    return write_demos(tmp_path / "small.hdf5", [6, 5, 7, 6, 5, 6])


def train_ci_run(folder: Path, head: str = DEFAULT_HEAD) -> Path:
    """A ci policy trained ten steps on synthetic demos (through the CLI): enough to roll out,
    too small to place."""
    from workbench.cli import main

    data = write_demos(folder / "d.hdf5", [6, 5, 7, 6])
    args = ["train", "--data", str(data), "--demos", "3", "--preset", "ci", "--steps", "10"]
    args += ["--policy", head]
    assert main([*args, "--out", str(folder / "run")]) == 0
    return folder / "run"
