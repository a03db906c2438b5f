"""The seed tree: one seed, distinct named streams, fresh streams for a resumed run."""

from __future__ import annotations

import numpy as np
import pytest

from pvp.errors import ConfigError
from pvp.seeding import BRANCHES, SeedTree


def _draws(rng: np.random.Generator) -> tuple[int, ...]:
    return tuple(int(v) for v in rng.integers(0, 2**62, size=4))


def _every_stream(tree: SeedTree, episodes: int = 0, interventions: int = 0) -> dict:
    streams = tree.collection(episodes, interventions)
    return {
        "cycles": _draws(streams.cycles),
        "depth_noise": _draws(streams.depth_noise),
        "calibration": _draws(streams.calibration),
        "teaching": _draws(tree.teaching(episodes, interventions).teacher),
        "teaching_starts": _draws(tree.teaching(episodes, interventions).pick_up.cycles),
        "teaching_depth": _draws(tree.teaching(episodes, interventions).pick_up.depth_noise),
        "policy_batches": _draws(tree.policy_batches()),
        "policy_weights": (tree.policy_weights_seed(),),
        "evaluation_start": _draws(tree.evaluation_start(0, 0)),
        "evaluation_policy": (tree.evaluation_policy_seed(0),),
        "evaluation_depth_noise": _draws(tree.evaluation_streams(0).depth_noise),
        "evaluation_cycles": _draws(tree.evaluation_streams(0).cycles),
    }


def test_the_same_seed_gives_the_same_streams_and_each_stream_is_its_own() -> None:
    a, b = _every_stream(SeedTree(0)), _every_stream(SeedTree(0))
    assert a == b
    assert len(set(a.values())) == len(a)  # no two streams draw the same numbers
    assert set(_every_stream(SeedTree(1)).values()).isdisjoint(a.values())


def test_a_resumed_run_gets_fresh_streams_and_the_same_calibration() -> None:
    tree = SeedTree(3)
    fresh, resumed = _every_stream(tree), _every_stream(tree, episodes=5, interventions=2)
    for name in ("cycles", "depth_noise", "teaching", "teaching_starts", "teaching_depth"):
        assert fresh[name] != resumed[name]
    assert _every_stream(tree, 5, 1)["cycles"] != resumed["cycles"]
    for name in ("calibration", "policy_batches", "policy_weights", "evaluation_start"):
        assert fresh[name] == resumed[name]  # they do not depend on the collection's progress


def test_evaluation_starts_never_share_a_stream_with_any_collection() -> None:
    # The first spawn-key entry names the branch, so no seed and no position of a collection
    # builds the SeedSequence of an evaluation stream.
    evaluation = [
        SeedTree(s).sequence("evaluation", k, i, a)
        for s in range(20)
        for k in range(4)
        for i in range(3)
        for a in range(2)
    ]
    collection = [
        SeedTree(s).sequence("collection", e, i, k)
        for s in range(20)
        for e in range(4)
        for i in range(3)
        for k in range(2)
    ]
    assert {q.spawn_key[0] for q in evaluation} == {BRANCHES["evaluation"]}
    assert {q.spawn_key[0] for q in collection} == {BRANCHES["collection"]}
    states = {tuple(q.generate_state(4)) for q in collection}
    assert not states & {tuple(q.generate_state(4)) for q in evaluation}
    assert len(states) == len(collection)


@pytest.mark.parametrize("seed", [-1, 1.5, True, "0", 2**32, 2**64])
def test_a_seed_must_be_an_integer_in_range(seed) -> None:
    with pytest.raises(ConfigError, match=r"seed must be an integer in \[0, 4294967295\]"):
        SeedTree(seed)


def test_an_unknown_stream_or_a_negative_position_is_refused() -> None:
    with pytest.raises(ConfigError, match="unknown stream"):
        SeedTree(0).sequence("weather")
    with pytest.raises(ConfigError, match="non-negative"):
        SeedTree(0).collection(episodes=-1)
