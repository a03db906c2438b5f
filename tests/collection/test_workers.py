"""Collection on workers: a run is cut into chunks, and the file does not depend on who ran them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pvp.collection.chunks as chunks_module
from pvp.collection.ablation import run_robustness
from pvp.collection.chunks import CHUNK_EPISODES, ChunkRunner, plan_chunks
from pvp.collection.config import CollectionConfig
from pvp.collection.run import collect
from pvp.executor import InOrder, LocalPool, in_order
from tests.collection.test_collect import _content


def test_the_chunks_of_a_run_add_up_to_what_the_file_lacks() -> None:
    cfg = CollectionConfig(seed=0)
    chunks = plan_chunks(cfg, 3 * CHUNK_EPISODES + 2, origin=(5, 1))
    assert [c.episodes for c in chunks] == [CHUNK_EPISODES, CHUNK_EPISODES, 5]
    assert [c.index for c in chunks] == [0, 1, 2]
    assert {c.origin for c in chunks} == {(5, 1)}
    assert plan_chunks(cfg, 4, origin=(4, 0)) == []
    # Each chunk's object schedule and rack arrangement start at the episode it begins with.
    assert [c.first_episode for c in chunks] == [5, 5 + CHUNK_EPISODES, 5 + 2 * CHUNK_EPISODES]


def test_results_are_handed_on_in_job_order_whatever_order_they_finish_in() -> None:
    order = InOrder()
    assert order.push(2, "c") == []
    assert order.push(0, "a") == ["a"]
    assert order.push(1, "b") == ["b", "c"]
    assert list(in_order(iter([(1, "y"), (2, "z"), (0, "x")]))) == ["x", "y", "z"]


def _summary(results) -> list[tuple]:
    return [
        (r.outcome, r.object_name, None if r.actions is None else r.actions.tobytes())
        for r in results
    ]


@pytest.mark.slow
def test_a_runner_that_ran_a_chunk_before_collects_the_next_as_a_fresh_one_does() -> None:
    cfg = CollectionConfig(seed=3)
    first, second = plan_chunks(cfg, 4)[0], dataclasses.replace(plan_chunks(cfg, 4)[0], index=1)
    first, second = dataclasses.replace(first, episodes=2), dataclasses.replace(second, episodes=2)
    used, fresh = ChunkRunner(cfg), ChunkRunner(cfg)
    try:
        list(used.cycles(first))
        camera = used.bundle.camera
        again = list(used.cycles(second))
        assert _summary(again) == _summary(fresh.cycles(second))
        assert used.bundle.camera is camera  # the renderer is kept, its errors redrawn
    finally:
        used.close()
        fresh.close()
    assert sum(r.outcome == "success" for r in again) == 2


@pytest.mark.slow
def test_two_workers_write_the_same_file_as_one(tmp_path, monkeypatch) -> None:
    # Chunks of one episode, so that four episodes make four jobs for the pool to share.
    monkeypatch.setattr(chunks_module, "CHUNK_EPISODES", 1)
    cfg = CollectionConfig(seed=1)
    here, pooled = tmp_path / "here.hdf5", tmp_path / "pooled.hdf5"
    collect(cfg, 4, here)
    with LocalPool(2) as pool:
        stats = collect(cfg, 4, pooled, executor=pool)
    assert stats.episodes == 4
    assert _content(pooled) == _content(here)


@pytest.mark.slow
def test_the_robustness_ablation_on_workers_gives_the_rows_it_gives_in_one_process(
    monkeypatch,
) -> None:
    monkeypatch.setattr(chunks_module, "CHUNK_EPISODES", 1)
    cfg = CollectionConfig(seed=2)
    cycles: dict[str, list[int]] = {}
    here = run_robustness(cfg, 2)
    with LocalPool(2) as pool:
        pooled = run_robustness(
            cfg, 2, lambda name, r, s: cycles.setdefault(name, []).append(r.cycle), pool
        )
    assert pooled == here
    # Each variant's cycles reach the caller in order, numbered through the run.
    assert all(numbers == list(range(1, len(numbers) + 1)) for numbers in cycles.values())
    assert np.all([row.episodes == 2 for row in pooled])
