"""A dataset to export: placed and unplaced demos, extra observations, frames that differ at
every step, written through the real writer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pvp.dataset import DatasetMeta, DatasetWriter, EpisodeData

LENGTHS = (7, 5, 9, 6, 8)
PLACED = (True, False, True, True, False)
QUERY = "green plate"


def frames(t: int, seed: int) -> np.ndarray:
    """(t, 128, 128, 3) frames: dim noise with a bright block that moves 12 px a step, so
    every frame is far from its neighbours."""
    rng = np.random.default_rng(seed)
    out = rng.integers(0, 40, size=(t, 128, 128, 3), dtype=np.uint8)
    for k in range(t):
        x = (12 * k) % 96
        out[k, 32:96, x : x + 32] = (220, 180, 60)
    return out


def write_dataset(path: Path, lengths=LENGTHS, placed=PLACED, meta=None) -> Path:
    config = {"query": QUERY, "reversal": {"dt": 0.2, "release_steps": 5}}
    meta = meta or DatasetMeta("pvp", "none", "dishrack", True, 11, config)
    with DatasetWriter(path, meta) as writer:
        for i, (t, ok) in enumerate(zip(lengths, placed, strict=True)):
            rng = np.random.default_rng(i)
            obs = {
                "wrist_rgb": frames(t, i),
                "ee_pose": np.column_stack(
                    [rng.normal(size=(t, 3)), np.tile([1, 0, 0, 0], (t, 1))]
                ),
                "gripper": (np.arange(t) < t - 2).astype(float)[:, None],
                "finger_opening": rng.uniform(0, 0.04, size=(t, 1)),
                "target_pose": rng.normal(size=(t, 7)),
            }
            actions = rng.normal(scale=0.01, size=(t, 7))
            attrs = {"placed": ok, "object": f"plate_{i % 2}", "slot": f"slot_{i}"}
            attrs["regrasps"] = i % 3
            if i == 2:
                attrs["tactile_status"] = "partial"  # one demo's own attribute
            if i == 4:
                attrs["source"] = "correction"  # a corrected rollout among PvP demos
            writer.add_episode(EpisodeData(actions, rng.normal(size=(t, 4)), obs, attrs))
    return path


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    return write_dataset(tmp_path / "pvp.hdf5")
