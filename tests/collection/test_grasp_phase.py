"""The grasping phase on a known grasp: TR repairs a shallow pinch, or lets go of it."""

from __future__ import annotations

import pytest

from pvp.collection.config import CollectionConfig
from pvp.collection.grasp import GraspOutcome, execute_grasp, let_go
from pvp.grasping.antipodal import GraspPlan, pregrasp_of
from pvp.placement import placement_status, touches_fingers
from pvp.sim.reference_grasps import plate_rim_grasp
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene
from pvp.sim.sensors import TactileSensor

SHALLOW = 0.004  # m past the rim's top: the pads hold only the rim's crown


def _grasp(cfg: CollectionConfig, depth: float) -> tuple[SimRobot, GraspPlan, GraspOutcome]:
    scene = build_scene(cfg.scene)
    robot = SimRobot(scene)
    grasp = plate_rim_grasp(scene, "green_plate", depth=depth)
    plan = GraspPlan(grasp, pregrasp_of(grasp, 0.15), 1, 1, "green_plate", width=0.014)
    return robot, plan, execute_grasp(robot, plan, cfg, TactileSensor(scene))


def test_tr_regrasps_a_shallow_pinch_into_full_contact() -> None:
    _, _, outcome = _grasp(CollectionConfig(ablation="ccg+tr"), SHALLOW)
    assert outcome.regrasps >= 1
    assert outcome.status == "full" and outcome.trusted
    assert min(outcome.active_taxels) >= 20


@pytest.mark.parametrize("depth", [0.0, SHALLOW])
def test_tr_lets_go_of_a_grasp_it_still_distrusts(depth: float) -> None:
    # No regrasp allowed: the shallow pinch stays partial, the pinch above the rim empty.
    cfg = CollectionConfig(ablation="ccg+tr", max_regrasps=0)
    robot, plan, outcome = _grasp(cfg, depth)
    assert outcome.status in ("partial", "empty") and not outcome.trusted
    let_go(robot, plan, cfg)
    scene = robot.scene
    assert not touches_fingers(scene, "green_plate")
    assert placement_status(scene, "green_plate").success  # still standing in its slot


def test_without_tr_nothing_tells_a_shallow_grasp_apart() -> None:
    _, _, outcome = _grasp(CollectionConfig(ablation="ccg"), SHALLOW)
    assert outcome.regrasps == 0 and outcome.trusted
    assert outcome.status == "partial"  # measured, but nothing acts on it
