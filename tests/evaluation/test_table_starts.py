"""Table starts: each plate picked up from the stand beside the rack, held up high, its slot
free, rolled out in the scene it was drawn in; rack starts drawn plate by plate in the default
scene."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from pvp.collection.bundle import SimBundle
from pvp.collection.config import CollectionConfig
from pvp.collection.start import fixed_clearance_position
from pvp.errors import ConfigError
from pvp.evaluation.evaluate import evaluate
from pvp.evaluation.kinds import TABLE_HOME
from pvp.evaluation.rollout import RolloutConfig, restore
from pvp.evaluation.starts import draw_start, load_starts, make_starts, save_starts
from pvp.seeding import SeedTree
from pvp.sim.config import DEFAULT_PLATES, SceneConfig
from pvp.sim.placement import bodies_touch, plate_bottom, touches_fingers
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene
from pvp.sim.world import SimWorld

from .test_starts import HoldStill

PLATES = [p.name for p in DEFAULT_PLATES]
SEED = 4
HIDDEN = 5  # a geom group no camera shows: where the tests put the stand to look past it


@pytest.fixture(scope="module")
def table_starts():
    return make_starts("dishrack", len(PLATES), seed=SEED, kind="table")


def test_each_plate_is_picked_up_from_the_stand_and_held_at_the_clearance_pose(table_starts):
    assert [s.object_name for s in table_starts] == PLATES
    for s in table_starts:
        assert s.kind == "table" and s.home == TABLE_HOME
        assert s.scene.rack.table_plate == s.object_name
        assert s.attempts <= 3, f"{s.object_name} took {s.attempts} pick-ups off the stand"
        scene = build_scene(s.scene)
        robot = SimRobot(scene)
        restore(SimWorld(robot), s)
        assert touches_fingers(scene, s.object_name)
        assert not _touches_stand(scene, s.object_name)  # carried off the stand
        assert plate_bottom(scene, s.object_name)[2] > scene.stand.top + 0.2  # high above it
        fixed = fixed_clearance_position(scene, CollectionConfig())
        held = scene.tcp_pose()[:3, 3]
        assert np.all(np.abs(held - fixed) < 0.1), f"TCP at {held}, clearance {fixed}"
        # Its own slot is free: no other plate is in it, and success means any free slot.
        own = f"slot_{s.scene.rack.plate_slots[PLATES.index(s.object_name)]}"
        assert own not in s.taken and len(s.taken) == len(PLATES) - 1


def _touches_stand(scene, name: str) -> bool:
    return bodies_touch(scene, name, "plate_stand")


def test_a_start_restores_only_in_the_scene_it_was_drawn_in(table_starts):
    table = table_starts[0]
    with pytest.raises(ConfigError, match="was drawn in another scene"):
        restore(SimWorld(SimRobot(build_scene())), table)
    rack = dataclasses.replace(table, scene=SceneConfig())
    with pytest.raises(ConfigError, match="was drawn in another scene"):
        restore(SimWorld(SimRobot(build_scene(table.scene))), rack)


def test_evaluate_rolls_table_starts_out_in_their_own_scenes(table_starts):
    records = evaluate(HoldStill(), "dishrack", table_starts[:2], RolloutConfig(horizon=2))
    assert [r.home for r in records] == [TABLE_HOME, TABLE_HOME]
    assert all(r.failure == "gripper never opened" and not r.own_target for r in records)
    with pytest.raises(ConfigError, match="not the table task's"):
        evaluate(HoldStill(), "table", table_starts[:1])


def test_table_starts_round_trip_through_their_file(table_starts, tmp_path):
    save_starts(tmp_path / "starts.npz", table_starts)
    back = load_starts(tmp_path / "starts.npz")
    for a, b in zip(table_starts, back, strict=True):
        assert (a.scene, a.kind, a.home, a.attempts) == (b.scene, b.kind, b.home, b.attempts)
        assert np.array_equal(a.state, b.state)


def _rack_pixels(scene, renderer: mujoco.Renderer, shown: bool) -> np.ndarray:
    """Pixels of the wrist view that show the rack, with the stand shown or hidden."""
    option = mujoco.MjvOption()
    option.geomgroup[HIDDEN] = int(shown)
    renderer.enable_segmentation_rendering()
    renderer.update_scene(scene.data, "wrist", option)
    seg = renderer.render()
    renderer.disable_segmentation_rendering()
    rack = scene.model.body("rack").id
    is_geom = (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (seg[..., 0] >= 0)
    geom = np.where(is_geom, seg[..., 0], 0)
    return is_geom & (scene.model.geom_bodyid[geom] == rack)


def test_the_stand_hides_no_part_of_the_rack_from_the_wrist_camera(table_starts):
    # From the clearance pose and on the way down to the plate's own slot (beside the stand).
    start = table_starts[0]
    scene = build_scene(start.scene)
    stand = scene.model.body("plate_stand").id
    scene.model.geom_group[scene.model.geom_bodyid == stand] = HIDDEN
    robot = SimRobot(scene)
    restore(SimWorld(robot), start)
    own = scene.slots[start.scene.rack.plate_slots[0]]
    path = np.linspace(start.target[:3, 3], [*own.center[:2], scene.rack.tine_top + 0.25], 4)
    with mujoco.Renderer(scene.model, 128, 128) as renderer:
        for point in path:
            goal = start.target.copy()
            goal[:3, 3] = point
            robot.move_to(goal, speed=0.3, settle=0.1)
            hidden = _rack_pixels(scene, renderer, shown=False)
            assert hidden.mean() > 0.01  # the rack is in view: over 1 % of the image
            assert np.array_equal(_rack_pixels(scene, renderer, shown=True), hidden)


def test_rack_starts_come_from_one_bundle_of_the_default_scene_plate_by_plate():
    # Rack starts are drawn by one bundle of the default scene on the evaluation streams,
    # start i asking the planner for plate i alone, down to the last bit.
    starts = make_starts("dishrack", 2, seed=SEED)
    cfg = CollectionConfig(task="dishrack")
    with SimBundle(cfg, SeedTree(SEED).evaluation_streams(cfg.seed)) as bundle:
        reference = [draw_start(bundle, i, SEED, query=PLATES[i]) for i in range(2)]
    for s, ref in zip(starts, reference, strict=True):
        assert s.kind == "rack" and s.scene == SceneConfig() and s.home.startswith("slot_")
        assert np.array_equal(s.state, ref.state) and np.array_equal(s.target, ref.target)


def test_the_table_task_has_no_table_start():
    with pytest.raises(ConfigError, match="needs a dishrack policy"):
        make_starts("table", 1, kind="table")
    with pytest.raises(ConfigError, match="valid starts are rack, table"):
        make_starts("dishrack", 1, kind="shelf")
