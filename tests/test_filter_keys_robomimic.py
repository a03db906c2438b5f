"""robomimic's own ``SequenceDataset`` reads a dataset through its filter keys.

robomimic 0.3.0 (the newest on PyPI) runs beside the CPU torch when installed without its
declared dependencies, which pull a CUDA torch and torchvision it does not need here:
``pip install --no-deps robomimic==0.3.0 termcolor`` (as ``.ci/run`` does). Where it is not
installed this file is skipped.
"""

from __future__ import annotations

import numpy as np
import pytest

from pvp.dataset import open_dataset
from tests.policy.conftest import write_demos

pytest.importorskip("robomimic")

import robomimic.utils.obs_utils as ObsUtils  # noqa: E402
from robomimic.utils.dataset import SequenceDataset  # noqa: E402

OBS = {"low_dim": ["ee_pose", "gripper"], "rgb": ["wrist_rgb"]}
PLACED = [True, False, True, True, False, True, True, True, True, False]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    path = tmp_path_factory.mktemp("robomimic") / "d.hdf5"
    return write_demos(path, [4, 5, 6, 4, 5, 6, 4, 5, 6, 4], placed=PLACED)


def _sequence_dataset(path, key: str) -> SequenceDataset:
    ObsUtils.initialize_obs_utils_with_obs_specs({"obs": OBS})
    return SequenceDataset(
        hdf5_path=str(path),
        obs_keys=tuple(OBS["low_dim"] + OBS["rgb"]),
        dataset_keys=("actions",),
        load_next_obs=False,
        frame_stack=1,
        seq_length=1,
        hdf5_cache_mode=None,
        filter_by_attribute=key,
    )


@pytest.mark.parametrize("key", ["2_demos", "4_demos", "placed"])
def test_sequence_dataset_reads_the_demos_a_filter_key_names(dataset, key):
    reader = open_dataset(dataset)
    placed = [f"demo_{i}" for i in reader.placed_indices()]
    wanted = placed if key == "placed" else placed[: int(key.partition("_")[0])]
    loaded = _sequence_dataset(dataset, key)
    assert loaded.demos == wanted
    lengths = {f"demo_{i}": n for i, n in zip(reader.indices, reader.lengths, strict=True)}
    assert len(loaded) == sum(lengths[name] for name in wanted)
    # Its first sample is the first step of the key's first demo, as the file stores it.
    first = reader.episode(int(wanted[0].partition("_")[2]))
    sample = loaded[0]
    np.testing.assert_allclose(sample["actions"][0], first.actions[0], rtol=1e-6)
    np.testing.assert_allclose(sample["obs"]["ee_pose"][0], first.obs["ee_pose"][0], rtol=1e-6)
    # The loader hands frames over as stored (uint8, H x W x 3); training scales them later.
    np.testing.assert_array_equal(sample["obs"]["wrist_rgb"][0], first.obs["wrist_rgb"][0])
