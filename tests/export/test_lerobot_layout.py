"""The LeRobot export against the v3.0 layout, read with pyarrow: the metadata, every frame
row against the HDF5, episode boundaries, the video's frames and where each episode lies."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import h5py
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pvp.dataset import DatasetMeta, open_dataset
from pvp.errors import DatasetError
from pvp.export.lerobot import (
    STATE_KEY,
    VIDEO_KEY,
    LeRobotExportConfig,
    export_lerobot,
)

from .conftest import LENGTHS, PLACED, QUERY, write_dataset


@pytest.fixture
def exported(dataset: Path, tmp_path: Path) -> Path:
    # 16 frames a file: the five episodes (35 frames) need three data files and three videos.
    export_lerobot(dataset, tmp_path / "lerobot", LeRobotExportConfig(max_file_frames=16))
    return tmp_path / "lerobot"


def _info(root: Path) -> dict:
    return json.loads((root / "meta/info.json").read_text())


def _episodes(root: Path) -> list[dict]:
    return pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()


def _data(root: Path) -> pa.Table:
    paths = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    return pa.concat_tables([pq.read_table(p) for p in paths])


def test_info_json_has_the_version_rate_paths_and_totals(exported: Path):
    info = _info(exported)
    assert info["codebase_version"] == "v3.0" and info["fps"] == 5
    assert info["total_episodes"] == len(LENGTHS) and info["total_frames"] == sum(LENGTHS)
    assert info["total_tasks"] == 1 and info["splits"] == {"train": f"0:{len(LENGTHS)}"}
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] == (
        "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    )
    features = info["features"]
    assert features["action"]["shape"] == [7] and features[STATE_KEY]["shape"] == [8]
    assert features[VIDEO_KEY]["dtype"] == "video"
    assert features[VIDEO_KEY]["shape"] == [128, 128, 3]
    assert features["observation.target_pose"]["shape"] == [7]
    assert features["observation.finger_opening"]["shape"] == [1]


def test_the_frame_columns_are_the_features_with_their_dtypes(exported: Path):
    features = _info(exported)["features"]
    table = _data(exported)
    assert set(table.column_names) == {k for k, f in features.items() if f["dtype"] != "video"}
    for name in table.column_names:
        feature, arrow = features[name], table.schema.field(name).type
        if feature["shape"] == [1]:
            assert arrow == pa.from_numpy_dtype(np.dtype(feature["dtype"])), name
        else:
            assert pa.types.is_fixed_size_list(arrow) and arrow.list_size == feature["shape"][0]
            assert arrow.value_type == pa.float32(), name


def test_indices_run_on_and_episodes_start_where_their_rows_do(exported: Path, dataset: Path):
    table, episodes = _data(exported), _episodes(exported)
    n = sum(LENGTHS)
    assert table.column("index").to_pylist() == list(range(n))
    episode_index = np.array(table.column("episode_index").to_pylist())
    frame_index = np.array(table.column("frame_index").to_pylist())
    timestamps = np.array(table.column("timestamp").to_pylist())
    reader = open_dataset(dataset)
    for k, (row, length) in enumerate(zip(episodes, reader.lengths, strict=True)):
        start, stop = row["dataset_from_index"], row["dataset_to_index"]
        assert row["episode_index"] == k and row["length"] == length == stop - start
        assert (episode_index[start:stop] == k).all()
        assert frame_index[start:stop].tolist() == list(range(length))
        np.testing.assert_allclose(timestamps[start:stop], np.arange(length) / 5, atol=1e-6)
    assert episodes[-1]["dataset_to_index"] == n


def test_rows_hold_the_hdf5_actions_and_state(exported: Path, dataset: Path):
    table, episodes = _data(exported), _episodes(exported)
    actions = np.array(table.column("action").to_pylist())
    state = np.array(table.column(STATE_KEY).to_pylist())
    target = np.array(table.column("observation.target_pose").to_pylist())
    reader = open_dataset(dataset)
    for row, i in zip(episodes, reader.indices, strict=True):
        ep, rows = reader.episode(i), slice(row["dataset_from_index"], row["dataset_to_index"])
        np.testing.assert_allclose(actions[rows], ep.actions, rtol=1e-6, atol=1e-7)
        both = np.concatenate([ep.obs["ee_pose"], ep.obs["gripper"]], axis=1)
        np.testing.assert_allclose(state[rows], both, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(target[rows], ep.obs["target_pose"], rtol=1e-6, atol=1e-6)


def test_each_episode_lies_whole_in_the_files_its_row_names(exported: Path):
    episodes = _episodes(exported)
    files = sorted({(r["data/chunk_index"], r["data/file_index"]) for r in episodes})
    assert len(files) == 3  # 16 frames a file
    video = f"videos/{VIDEO_KEY}"
    for chunk, file in files:
        rows = [
            r for r in episodes if (r["data/chunk_index"], r["data/file_index"]) == (chunk, file)
        ]
        data = pq.read_table(exported / f"data/chunk-{chunk:03d}/file-{file:03d}.parquet")
        assert sorted(set(data.column("episode_index").to_pylist())) == [
            r["episode_index"] for r in rows
        ]
        mp4 = exported / f"{video}/chunk-{chunk:03d}/file-{file:03d}.mp4"
        capture = cv2.VideoCapture(str(mp4))
        assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == data.num_rows
        capture.release()
        assert rows[0][f"{video}/from_timestamp"] == 0.0
        for before, after in zip(rows, rows[1:], strict=False):  # back to back in the video
            assert after[f"{video}/from_timestamp"] == before[f"{video}/to_timestamp"]
        for r in rows:
            assert r[f"{video}/chunk_index"] == chunk and r[f"{video}/file_index"] == file
            span = r[f"{video}/to_timestamp"] - r[f"{video}/from_timestamp"]
            assert span == pytest.approx(r["length"] / 5)


def _decoded(mp4: Path) -> np.ndarray:
    capture, out = cv2.VideoCapture(str(mp4)), []
    ok, frame = capture.read()
    while ok:
        out.append(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
        ok, frame = capture.read()
    capture.release()
    return np.array(out)


def test_the_video_shows_each_step_at_its_time(exported: Path, dataset: Path):
    reader = open_dataset(dataset)
    video = f"videos/{VIDEO_KEY}"
    for row, i in zip(_episodes(exported), reader.indices, strict=True):
        mp4 = exported / f"{video}/chunk-000/file-{row[f'{video}/file_index']:03d}.mp4"
        first = round(row[f"{video}/from_timestamp"] * 5)
        shown = _decoded(mp4)[first : first + row["length"]].astype(float)
        stored = reader.episode(i).obs["wrist_rgb"].astype(float)
        error = np.abs(shown - stored).mean(axis=(1, 2, 3))  # per frame, in 0-255 levels
        shifted = np.abs(shown[1:] - stored[:-1]).mean(axis=(1, 2, 3))  # one step off
        assert error.max() < 8.0, error
        assert (shifted > 2 * error[1:]).all(), (error, shifted)


def test_episodes_say_placed_source_and_task(exported: Path, dataset: Path):
    episodes = _episodes(exported)
    assert [r["placed"] for r in episodes] == list(PLACED)
    assert [r["source"] for r in episodes] == ["pvp"] * 4 + ["correction"]
    assert all(r["tasks"] == [QUERY] for r in episodes)
    assert [r["hdf5_demo"] for r in episodes] == [f"demo_{i}" for i in range(len(LENGTHS))]
    assert [r["slot"] for r in episodes] == [f"slot_{i}" for i in range(len(LENGTHS))]
    assert [r["pvp/regrasps"] for r in episodes] == [0, 1, 2, 0, 1]
    assert [r["pvp/tactile_status"] for r in episodes] == [None, None, "partial", None, None]
    tasks = pq.read_table(exported / "meta/tasks.parquet")
    assert tasks.column("task").to_pylist() == [QUERY]
    assert tasks.column("task_index").to_pylist() == [0]
    assert tasks.schema.pandas_metadata["index_columns"] == ["task"]  # pandas' index


def test_stats_are_those_of_every_frame(exported: Path, dataset: Path):
    stats = json.loads((exported / "meta/stats.json").read_text())
    reader = open_dataset(dataset)
    actions = np.concatenate([reader.episode(i).actions for i in reader.indices])
    rgb = np.concatenate([reader.episode(i).obs["wrist_rgb"] for i in reader.indices])
    np.testing.assert_allclose(stats["action"]["mean"], actions.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(stats["action"]["std"], actions.std(axis=0), rtol=1e-4)
    np.testing.assert_allclose(stats["action"]["q50"], np.median(actions, axis=0), rtol=1e-5)
    assert stats["action"]["count"] == [sum(LENGTHS)]
    image = stats[VIDEO_KEY]
    assert np.array(image["mean"]).shape == (3, 1, 1)
    np.testing.assert_allclose(
        np.array(image["mean"]).ravel(), rgb.reshape(-1, 3).mean(axis=0) / 255, rtol=1e-9
    )
    np.testing.assert_allclose(
        np.array(image["std"]).ravel(), (rgb.reshape(-1, 3) / 255).std(axis=0), rtol=1e-6
    )
    assert np.array(image["max"]).ravel().tolist() == [220 / 255, 180 / 255, 60 / 255]
    assert stats["episode_index"]["max"] == [len(LENGTHS) - 1]


def test_the_provenance_keeps_what_the_format_has_no_place_for(exported: Path):
    kept = json.loads((exported / "meta/pvp_workbench.json").read_text())
    assert kept["seed"] == 11 and kept["noise_augmented"] is True
    assert kept["config"]["query"] == QUERY
    assert kept["filter_keys"]["placed"] == ["demo_0", "demo_2", "demo_3"]


def test_taught_demos_take_their_rate_and_the_tasks_default_query(tmp_path: Path):
    meta = DatasetMeta("kinesthetic", "simulated", "dishrack", False, 4, {"rate_hz": 5.0})
    path = write_dataset(tmp_path / "kin.hdf5", meta=meta)
    result = export_lerobot(path, tmp_path / "out")
    assert result.tasks == ("plates",)  # what a collection on the rack names by default
    assert _info(tmp_path / "out")["fps"] == 5
    episodes = _episodes(tmp_path / "out")
    assert [r["source"] for r in episodes[:4]] == ["kinesthetic"] * 4  # the file's source
    assert {r["teacher"] for r in episodes} == {"simulated"}


@pytest.mark.parametrize(
    "config, message",
    [({}, "does not say its data rate"), ({"rate_hz": 7.5}, "whole number of frames/s")],
)
def test_a_rate_lerobot_cannot_hold_is_refused_before_anything_is_written(
    tmp_path: Path, config, message
):
    meta = DatasetMeta("kinesthetic", "simulated", "dishrack", False, 4, config)
    path = write_dataset(tmp_path / "kin.hdf5", meta=meta)
    with pytest.raises(DatasetError, match=message):
        export_lerobot(path, tmp_path / "out")
    assert [p.name for p in tmp_path.iterdir()] == ["kin.hdf5"]


def test_demos_with_other_observations_than_the_first_are_refused_whole(tmp_path: Path):
    path = write_dataset(tmp_path / "pvp.hdf5")
    with h5py.File(path, "r+") as f:  # demo_3 without the target pose the others have
        del f["data/demo_3/obs/target_pose"]
    with pytest.raises(DatasetError, match="demo_3 has other observations than the first"):
        export_lerobot(path, tmp_path / "out")
    assert [p.name for p in tmp_path.iterdir()] == ["pvp.hdf5"]
