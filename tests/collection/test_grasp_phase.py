"""The grasping phase on a known grasp: TR repairs a shallow pinch or a tilted grasp, or lets
go of it."""

from __future__ import annotations

import numpy as np
import pytest

from pvp import se3
from pvp.collection.config import CollectionConfig
from pvp.collection.grasp import GraspOutcome, execute_grasp, let_go
from pvp.grasping.antipodal import GraspPlan
from pvp.grasping.tactile import TactileConfig
from pvp.se3 import pregrasp_of
from pvp.sim.config import DishRackConfig, SceneConfig
from pvp.sim.placement import placement_status, touches_fingers
from pvp.sim.reference_grasps import plate_rim_grasp
from pvp.sim.scene import build_scene
from pvp.sim.world import SimWorld

SHALLOW = 0.004  # m past the rim's top: the pads hold only the rim's crown


def _grasp(
    cfg: CollectionConfig,
    depth: float,
    tilt_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
    plate: str = "green_plate",
) -> tuple[SimWorld, GraspPlan, GraspOutcome]:
    scene = build_scene(cfg.scene)
    world = SimWorld.on(scene)
    grasp = plate_rim_grasp(scene, plate, depth=depth)
    grasp = grasp @ se3.make_pose(np.zeros(3), se3.rotvec_to_matrix(np.deg2rad(tilt_deg)))
    plan = GraspPlan(grasp, pregrasp_of(grasp, 0.15), 1, 1, plate, width=0.014)
    return world, plan, execute_grasp(world, plan, cfg)


def test_the_compliant_close_holds_the_thin_rimmed_plate_in_a_wide_slot() -> None:
    # In 60 mm slots the red plate leans about 20 degrees on its thin, round rim. Compliant
    # along the approach, each close pushed the hand out until the pads sat on the rim's
    # edge, and TR gave up after three regrasps; stiff along it, the first close holds.
    rack = DishRackConfig(num_slots=4, slot_pitch=0.06, plate_slots=(0, 1, 2, 3))
    cfg = CollectionConfig(ablation="ccg+tr", scene=SceneConfig(rack=rack))
    world, _, outcome = _grasp(cfg, 0.022, plate="red_plate")  # the TCP 12 mm past the rim
    assert outcome.status == "full" and outcome.trusted
    assert outcome.regrasps <= 1


def test_tr_regrasps_a_shallow_pinch_into_full_contact() -> None:
    _, _, outcome = _grasp(CollectionConfig(ablation="ccg+tr"), SHALLOW)
    assert outcome.regrasps >= 1
    assert outcome.status == "full" and outcome.trusted
    assert min(outcome.active_taxels) >= 20


def _misalignment_deg(world: SimWorld) -> float:
    """Angle between the closing axis and the plate's normal."""
    scene = world.scene
    cos = abs(float(scene.tcp_pose()[:3, 1] @ scene.object_pose("green_plate")[:3, 2]))
    return float(np.degrees(np.arccos(min(1.0, cos))))


@pytest.mark.parametrize("tilt_deg", [(12.0, 0.0, 0.0), (0.0, 0.0, 18.0), (10.0, 0.0, 10.0)])
def test_tr_turns_a_tilted_grasp_into_full_contact(tilt_deg: tuple[float, float, float]) -> None:
    # The closing axis tilted off the plate's normal, as a bad normal estimate makes it: the
    # pads touch the plate at opposite ends, and pushing deeper cannot fix that.
    world, _, outcome = _grasp(CollectionConfig(ablation="ccg+tr"), 0.018, tilt_deg)
    assert outcome.status == "full" and 1 <= outcome.regrasps <= 3
    turned = _misalignment_deg(world)
    assert turned < 6.0
    no_turn = CollectionConfig(
        ablation="ccg+tr", tactile=TactileConfig(min_tilt_offset=1.0, min_tilt_deg=45.0)
    )
    world, _, outcome = _grasp(no_turn, 0.018, tilt_deg)
    assert outcome.status == "partial" and outcome.regrasps == 3
    # Without the turn the closing axis stays further off the plate's normal.
    assert _misalignment_deg(world) > turned + 1.0


@pytest.mark.parametrize("tilt_deg", [(12.0, 0.0, 0.0), (10.0, 0.0, 10.0)])
def test_the_pads_depth_slope_squares_a_tilted_grasp_in_fewer_regrasps(
    tilt_deg: tuple[float, float, float],
) -> None:
    # The face both pads press on, read from their depths, turns the hand by its tilt; the
    # patches' offset alone turns it by a capped guess, once more each time it reads partial.
    face = CollectionConfig(ablation="ccg+tr", tactile=TactileConfig(min_tilt_offset=1.0))
    world, _, by_face = _grasp(face, 0.018, tilt_deg)
    assert by_face.status == "full" and _misalignment_deg(world) < 6.0
    offset = CollectionConfig(ablation="ccg+tr", tactile=TactileConfig(min_tilt_deg=45.0))
    _, _, by_offset = _grasp(offset, 0.018, tilt_deg)
    assert 1 <= by_face.regrasps < by_offset.regrasps


@pytest.mark.parametrize("depth", [0.0, SHALLOW])
def test_tr_lets_go_of_a_grasp_it_still_distrusts(depth: float) -> None:
    # No regrasp allowed: the shallow pinch stays partial, the pinch above the rim empty.
    cfg = CollectionConfig(ablation="ccg+tr", max_regrasps=0)
    world, plan, outcome = _grasp(cfg, depth)
    assert outcome.status in ("partial", "empty") and not outcome.trusted
    let_go(world, plan, cfg)
    scene = world.scene
    assert not touches_fingers(scene, "green_plate")
    assert placement_status(scene, "green_plate").success  # still standing in its slot


def test_without_tr_nothing_tells_a_shallow_grasp_apart() -> None:
    _, _, outcome = _grasp(CollectionConfig(ablation="ccg"), SHALLOW)
    assert outcome.regrasps == 0 and outcome.trusted
    assert outcome.status == "partial"  # measured, but nothing acts on it
