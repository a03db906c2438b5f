"""Dataset metadata has one schema: every source's file reads through the same fields, and
what readers take from the per-source config is read and checked in one place."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import h5py
import pytest

from pvp.collection.config import CollectionConfig
from pvp.collection.run import dataset_meta
from pvp.dataset import DatasetMeta, DatasetWriter, open_dataset
from pvp.errors import DatasetError
from teleop.start import teaching_meta


def test_each_sources_config_reads_through_the_same_fields():
    pvp = dataset_meta(CollectionConfig(task="dishrack", query="green plate"))
    taught = teaching_meta("simulated", CollectionConfig(task="dishrack"))
    assert pvp.source == "pvp" and taught.source == "kinesthetic"
    assert pvp.rate_hz == pytest.approx(1.0 / pvp.config["reversal"]["dt"])
    assert taught.rate_hz == pytest.approx(taught.config["rate_hz"])
    assert pvp.scene == pvp.config["scene"] and taught.scene == taught.config["scene"]
    assert pvp.query == "green plate" and taught.query is None


def test_a_config_that_does_not_say_reads_as_none():
    bare = DatasetMeta("kinesthetic", "human", "dishrack", False, 0, {"query": "  "})
    assert (bare.scene, bare.rate_hz, bare.query) == (None, None, None)


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"rate_hz": 0}, "config's rate_hz must be a positive number, got 0"),
        ({"rate_hz": "5"}, "config's rate_hz must be a positive number, got '5'"),
        ({"reversal": {"dt": -0.2}}, "config's reversal.dt must be a positive number"),
        ({"reversal": 0.2}, "config's reversal must be an object, got 0.2"),
        ({"scene": "rack"}, "config's scene must be an object, got 'rack'"),
        ({"query": 3}, "config's query must be text, got 3"),
    ],
)
def test_a_config_key_readers_use_holding_the_wrong_kind_is_one_line(config, message):
    with pytest.raises(DatasetError, match=message) as info:
        DatasetMeta("pvp", "none", "plate_rack", False, 0, config)
    assert "\n" not in str(info.value)


def test_a_file_whose_config_holds_the_wrong_kind_is_refused_where_it_is_read(tmp_path: Path):
    path = tmp_path / "d.hdf5"
    meta = DatasetMeta("kinesthetic", "human", "dishrack", False, 0, {"rate_hz": 5.0})
    DatasetWriter(path, meta).close()
    assert open_dataset(path).meta.rate_hz == 5.0
    with h5py.File(path, "a") as f:
        f["data"].attrs["config_json"] = json.dumps({"rate_hz": -5})
    with pytest.raises(DatasetError, match="bad metadata .config's rate_hz must be a positive"):
        open_dataset(path)


def test_a_file_stored_with_the_older_depth_model_name_resumes_under_todays(tmp_path: Path):
    # "gaussian" was the pixel-noise model's stored name: no option can ask for it now.
    cfg = CollectionConfig()
    cfg = dataclasses.replace(
        cfg,
        scene=dataclasses.replace(
            cfg.scene, camera=dataclasses.replace(cfg.scene.camera, depth_model="pixel-noise")
        ),
    )
    path = tmp_path / "d.hdf5"
    DatasetWriter(path, dataset_meta(cfg)).close()
    with h5py.File(path, "a") as f:
        stored = json.loads(f["data"].attrs["config_json"])
        stored["scene"]["camera"]["depth_model"] = "gaussian"
        f["data"].attrs["config_json"] = json.dumps(stored)
    with DatasetWriter(path, dataset_meta(cfg), resume=True) as writer:
        assert writer.episodes == 0
    assert open_dataset(path).meta.scene["camera"]["depth_model"] == "pixel-noise"
    with h5py.File(path, "r") as f:  # the file keeps what it was written with
        assert (
            json.loads(f["data"].attrs["config_json"])["scene"]["camera"]["depth_model"]
            == "gaussian"
        )
