"""Coverage: the object schedule, the rack's re-standing, and what the dataset records."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pvp.collection import cycle
from pvp.collection.bundle import SimBundle
from pvp.collection.config import CollectionConfig
from pvp.collection.cycle import PvPCycle
from pvp.collection.run import collect
from pvp.collection.schedule import arrangement, arrangement_index, scheduled_query
from pvp.collection.start import Unretrieved
from pvp.dataset import open_dataset
from pvp.errors import ConfigError
from pvp.sim.config import CameraConfig, SceneConfig
from pvp.sim.labels import SceneObject
from pvp.sim.placement import placement_status
from workbench.cli import main

PLATES = ("green_plate", "blue_plate", "red_plate", "wheat_straw_plate")
OBJECTS = [SceneObject(n, "plate", n.rsplit("_", 1)[0], (1, 1, 1, 1)) for n in PLATES]


def test_round_robin_takes_the_named_objects_in_turn_from_the_counter() -> None:
    turn = [scheduled_query("round-robin", "plates", OBJECTS, k) for k in range(9)]
    assert turn == [*PLATES, *PLATES, PLATES[0]]
    # A run resumed at episode 6, or a chunk starting there, goes on with the same turn.
    assert scheduled_query("round-robin", "plates", OBJECTS, 6) == turn[6]
    two = "red plate and green plate"
    both = [scheduled_query("round-robin", two, OBJECTS, k) for k in (0, 1, 2)]
    assert both == ["green_plate", "red_plate", "green_plate"]  # in scene order


def test_best_leaves_the_choice_among_all_named_objects_to_the_planner() -> None:
    assert {scheduled_query("best", "plates", OBJECTS, k) for k in range(5)} == {"plates"}


def test_the_rack_is_rearranged_every_shuffle_every_episodes() -> None:
    never, every3 = CollectionConfig(), CollectionConfig(shuffle_every=3)
    assert [arrangement_index(never, k) for k in (0, 5, 100)] == [0, 0, 0]
    assert [arrangement_index(every3, k) for k in range(7)] == [0, 0, 0, 1, 1, 1, 2]


def test_arrangements_come_from_the_seed_and_their_index_alone() -> None:
    cfg = CollectionConfig(seed=5, shuffle_every=2)
    assert arrangement(cfg, 0) == dict(zip(PLATES, (0, 3, 6, 9), strict=True))  # as built
    first = arrangement(cfg, 1)
    assert arrangement(CollectionConfig(seed=5, shuffle_every=7), 1) == first  # reproduced
    draws = [arrangement(cfg, i) for i in range(1, 6)]
    draws += [arrangement(CollectionConfig(seed=6, shuffle_every=2), 1)]
    assert len({tuple(d.values()) for d in draws}) == len(draws)  # each index, each seed
    for d in draws:
        assert set(d) == set(PLATES) and len(set(d.values())) == 4
        assert all(0 <= s < 10 for s in d.values())


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"schedule": "easiest"}, "valid schedules are best, round-robin"),
        ({"shuffle_every": -1}, "--shuffle-every must be a whole number"),
        ({"shuffle_every": True}, "--shuffle-every must be a whole number"),
        ({"shuffle_every": 2, "task": "table"}, "--task table has no rack"),
        ({"misses_before_help": -1}, "misses_before_help must be in"),
    ],
)
def test_bad_coverage_settings_are_refused(settings, message) -> None:
    with pytest.raises(ConfigError, match=message):
        CollectionConfig(**settings)


def test_restanding_puts_every_plate_in_its_new_slot_and_an_intervention_keeps_it() -> None:
    cfg = CollectionConfig(seed=5, shuffle_every=2)
    slots = arrangement(cfg, 1)
    with SimBundle(cfg) as bundle, SimBundle(cfg) as again:
        bundle.stand_for(1)
        assert bundle.arrangement == 0  # not due yet
        bundle.stand_for(2)
        again.stand_for(3)
        assert bundle.arrangement == again.arrangement == 1
        np.testing.assert_array_equal(bundle.start_state, again.start_state)  # reproduced
        assert not np.array_equal(bundle.start_state, bundle.scene.initial_state)
        for _ in range(2):  # settled in the new slots, and back there after a reset
            for name, slot in slots.items():
                status = placement_status(bundle.scene, name)
                assert status.success and status.target == f"slot_{slot}", (name, status)
            bundle.robot.set_target(bundle.robot.scene.tcp_pose())
            bundle.robot.wait(0.3)
            bundle.reset_scene()


def test_a_failed_cycle_is_counted_and_the_same_object_is_tried_again(monkeypatch) -> None:
    asked: list[str] = []

    def no_grasp(bundle, query, rng):
        asked.append(query)
        return Unretrieved("", f"no grasp: {query} hidden")

    monkeypatch.setattr(cycle, "pick_up", no_grasp)
    with SimBundle(CollectionConfig(seed=0, schedule="round-robin")) as bundle:
        cycles = PvPCycle(bundle, first_episode=5)
        results = [cycles.run_cycle() for _ in range(2)]
        assert [r.outcome for r in results] == ["miss", "miss"]  # nothing was disturbed
        assert cycles.episodes == 5  # no episode: the turn stays
        cycles.episodes = 6
        cycles.run_cycle()
    assert asked == ["blue_plate", "blue_plate", "red_plate"]  # episodes 5, 5, 6 of the turn


@pytest.mark.parametrize("limit", [3, 0])
def test_a_person_steps_in_after_misses_in_a_row_and_the_count_starts_again(
    limit: int, monkeypatch
) -> None:
    # Without it a plate the robot keeps failing on (the ideal camera sees it edge-on after
    # a place, and every rescan is the same) stopped the run after 20 misses in a row.
    resets = []
    monkeypatch.setattr(cycle, "pick_up", lambda c, q, r: Unretrieved("", "no grasp: edge-on"))
    reset = SimBundle.reset_scene
    monkeypatch.setattr(SimBundle, "reset_scene", lambda self: resets.append(1) or reset(self))
    with SimBundle(CollectionConfig(seed=0, misses_before_help=limit)) as bundle:
        resets.clear()
        cycles = PvPCycle(bundle)
        results = [cycles.run_cycle() for _ in range(4)]
    if limit:
        assert [r.outcome for r in results] == ["miss", "miss", "intervention", "miss"]
        assert "3 misses in a row, a person stepped in" in results[2].reason
        assert len(resets) == 1  # the plates are re-stood
    else:
        assert [r.outcome for r in results] == ["miss"] * 4 and not resets


@pytest.fixture(scope="module")
def round_robin_run(tmp_path_factory) -> Path:
    """Four episodes round-robin: two, then resumed to four. With the pixel-noise depth model:
    on the stereo camera's view TR gives up on most grasps of the wheat-straw plate."""
    out = tmp_path_factory.mktemp("schedule") / "rr.hdf5"
    camera = CameraConfig(depth_model="pixel-noise")
    cfg = CollectionConfig(seed=0, schedule="round-robin", scene=SceneConfig(camera=camera))
    collect(cfg, 2, out)
    collect(cfg, 4, out, resume=True)
    return out


def test_round_robin_visits_every_plate_in_turn_across_a_resume(round_robin_run: Path) -> None:
    r = open_dataset(round_robin_run)
    assert r.objects == PLATES
    assert r.slots == ("slot_0", "slot_3", "slot_6", "slot_9")  # each from its own slot
    assert [r.episode(i).attrs["arrangement"] for i in r.indices] == [0, 0, 0, 0]


def test_info_prints_the_counts_per_object_and_per_slot(round_robin_run: Path, capsys) -> None:
    assert main(["info", str(round_robin_run)]) == 0
    out = capsys.readouterr().out
    counts = "blue_plate 1, green_plate 1, red_plate 1, wheat_straw_plate 1"
    assert f"episodes by object: {counts}" in out
    assert "episodes by slot picked from: slot_0 1, slot_3 1, slot_6 1, slot_9 1" in out


def test_a_resume_with_another_rack_or_schedule_is_refused(round_robin_run: Path, capsys) -> None:
    for option in (["--slots", "8"], ["--schedule", "best"], ["--plate", "0.22:0.35"]):
        before = round_robin_run.read_bytes()
        argv = ["collect", "--out", str(round_robin_run), "--episodes", "5", "--resume", *option]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "cannot resume" in err and "config differs at" in err, err
        assert round_robin_run.read_bytes() == before
