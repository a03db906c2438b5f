"""The PvP cycle on the table task: the bowl onto the plate, the cup onto the coaster."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pvp.collection.bundle import SimBundle
from pvp.collection.config import CollectionConfig
from pvp.collection.cycle import PvPCycle
from pvp.grasping.planner import PlannerConfig, plan_grasp
from pvp.sim.config import SceneConfig
from pvp.sim.placement import placement_status
from pvp.sim.scene import build_scene
from pvp.tasks import TABLE
from tests.awake import awake_data

MAX_CYCLES = 10  # per object; a miss (TR let go) is retried: on the cup, most cycles miss


def test_table_task_has_its_own_planner_and_dishrack_keeps_the_default() -> None:
    assert CollectionConfig().planner == PlannerConfig()
    table = CollectionConfig(task="table").planner
    assert table != PlannerConfig()
    assert table.sampler.max_approach_angle_deg >= 30.0  # the bowl's wall flares 26 degrees


def test_vessels_rest_on_their_bottoms_with_walls_flaring_outward() -> None:
    scene = build_scene(SceneConfig(task="table"))
    m, d = scene.model, scene.data
    bowl = d.xpos[m.body("bowl").id].copy()
    geom = np.zeros(1, np.int32)
    out = np.array([1.0, 0.0, 0.0])
    # A horizontal ray from the bowl's axis meets the wall farther out the higher it starts.
    radii = [
        mujoco.mj_ray(m, d, bowl + np.array([0.0, 0.0, h]), out, None, 1, -1, geom)
        for h in (0.015, 0.035, 0.055)
    ]
    assert radii[0] < radii[1] < radii[2]
    mujoco.mj_step(m, d, 200)
    d = awake_data(scene)  # at rest they sleep, without contacts
    for name in ("bowl", "cup"):
        body = m.body(name).id
        touching = {
            m.geom(g).name
            for i in range(d.ncon)
            for g in (d.contact.geom1[i], d.contact.geom2[i])
            if m.geom_bodyid[g] == body
        }
        assert touching == {f"{name}_bottom"}


def test_objects_query_plans_grasps_on_both_vessels() -> None:
    cfg = CollectionConfig(task="table")
    with SimBundle(cfg) as bundle:
        frame = bundle.camera.capture()
        objects = list(bundle.scene.objects.values())
        names = set()
        for seed in range(8):
            plan = plan_grasp(frame, objects, "objects", np.random.default_rng(seed), cfg.planner)
            assert plan.num_pruned <= plan.num_candidates
            names.add(plan.object_name)
        assert names == {"bowl", "cup"}
        for query, name in (("bowl", "bowl"), ("mug", "cup"), ("cup", "cup")):
            plan = plan_grasp(frame, objects, query, np.random.default_rng(0), cfg.planner)
            assert plan.object_name == name and plan.num_pruned >= 5


@pytest.mark.parametrize("query", ["bowl", "cup"])
def test_table_cycle_collects_and_places_back(query: str) -> None:
    # Nobody steps in: the cycles retry until the first placement.
    cfg = CollectionConfig(task="table", query=query, seed=0, misses_before_help=0)
    with SimBundle(cfg) as bundle:
        scene, cycle = bundle.scene, PvPCycle(bundle)
        name = query
        outcomes = []
        for _ in range(MAX_CYCLES):
            start = scene.object_pose(name)  # a miss can nudge it: back where it was picked
            result = cycle.run_cycle()
            outcomes.append((result.outcome, result.reason))
            if result.outcome != "miss":
                break
        assert result.outcome == "success", outcomes
        assert result.object_name == name
        assert result.placement is not None and result.placement.target == TABLE.targets[name]
        assert result.episode_attrs()["placed_target"] == TABLE.targets[name]
        assert result.actions is not None and len(result.actions) > 20
        # It truly rests on its support: upright, at its resting height, near where it was.
        final = scene.object_pose(name)
        assert np.degrees(np.arccos(np.clip(final[2, 2], -1, 1))) < 5.0
        assert abs(final[2, 3] - start[2, 3]) < 0.003
        # Within 3 cm: the stereo camera's errors shift the grasp, and the cup's with them
        # (2.05 cm with seed 0; 2 cm was the bound on the pixel-noise camera).
        assert np.linalg.norm(final[:2, 3] - start[:2, 3]) < 0.03
        assert placement_status(scene, name).success


@pytest.mark.parametrize(("offset", "placed"), [(0.035, True), (0.07, False)])
def test_cup_is_on_the_coaster_while_the_coaster_carries_it(offset: float, placed: bool) -> None:
    scene = build_scene(SceneConfig(task="table"))
    m, d = scene.model, scene.data
    adr = m.jnt_qposadr[m.joint("cup_free").id]
    d.qpos[adr + 1] -= offset  # along -y, away from the bowl
    d.qpos[adr + 2] += 0.004
    mujoco.mj_step(m, d, 500)
    status = placement_status(scene, "cup")
    assert status.success == placed, status.reason
