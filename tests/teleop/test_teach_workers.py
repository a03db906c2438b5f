"""The simulated teacher on workers: chunks written in order, the same file as in one process."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import teleop.teach_run as teach_run
from pvp.collection.config import CollectionConfig
from pvp.dataset import DatasetWriter, EpisodeData, open_dataset
from pvp.executor import LocalPool
from teleop.errors import TeachingStalled
from teleop.simulated_teacher import CollectionStats
from teleop.start import teaching_meta
from teleop.teach_run import TeachChunkResult, plan_teach_chunks, teach_simulated_chunks
from tests.collection.test_collect import _content


def _episode(steps: int) -> EpisodeData:
    obs = {
        "wrist_rgb": np.zeros((steps, 128, 128, 3), np.uint8),
        "ee_pose": np.zeros((steps, 7)),
        "gripper": np.ones((steps, 1)),
    }
    return EpisodeData(np.zeros((steps, 7)), np.zeros((steps, 3)), obs, {"plate": "green_plate"})


def test_an_episode_survives_the_trip_from_a_worker() -> None:
    episode = _episode(4)
    back = pickle.loads(pickle.dumps(episode))
    assert back.attrs == episode.attrs and set(back.obs) == set(episode.obs)
    assert np.array_equal(back.obs["gripper"], episode.obs["gripper"])


class _Canned:
    """An executor whose jobs return prepared results (a worker that gave up, here)."""

    workers = 1

    def __init__(self, results):
        self.results = results

    def run(self, fn, jobs):
        yield from reversed(list(enumerate(self.results[: len(jobs)])))


def test_a_chunk_that_gave_up_is_written_then_the_run_stops_saying_what_was_kept(tmp_path):
    out = tmp_path / "kin.hdf5"
    writer = DatasetWriter(out, teaching_meta("simulated", CollectionConfig(seed=0)))
    fine = TeachChunkResult((_episode(5),) * 8, CollectionStats(8, 0, 0, (5,) * 8), None)
    gave_up = TeachChunkResult((_episode(6), None), CollectionStats(1, 1, 0, (6,)), "no luck")
    with pytest.raises(TeachingStalled, match=f"no luck; {out} keeps 9 demos"):
        teach_simulated_chunks(writer, 20, 0, executor=_Canned([fine, gave_up, fine]))
    reader = open_dataset(out)
    assert reader.lengths == (5,) * 8 + (6,) and reader.interventions == 1


def test_the_chunks_of_a_teaching_run_add_up_to_what_the_file_lacks() -> None:
    chunks = plan_teach_chunks("dishrack", 0, 19, (2, 1))
    assert [c.episodes for c in chunks] == [8, 8, 1] and {c.origin for c in chunks} == {(2, 1)}
    assert [c.first_episode for c in chunks] == [2, 10, 18]  # where each one's turn starts


@pytest.mark.slow
def test_two_workers_record_the_same_demos_as_one_process(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(teach_run, "CHUNK_EPISODES", 1)  # three demos, three jobs
    here, pooled = tmp_path / "here.hdf5", tmp_path / "pooled.hdf5"
    teach_simulated_chunks(
        DatasetWriter(here, teaching_meta("simulated", CollectionConfig(seed=4))), 3, 4
    )
    with LocalPool(2) as pool:
        stats = teach_simulated_chunks(
            DatasetWriter(pooled, teaching_meta("simulated", CollectionConfig(seed=4))),
            3,
            4,
            executor=pool,
        )
    assert stats.saved == 3
    assert _content(pooled) == _content(here)
