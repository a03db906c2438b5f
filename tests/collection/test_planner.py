"""Grasp planning on the real scene camera: query -> L candidates -> K on the masks -> one."""

from __future__ import annotations

import numpy as np
import pytest

from pvp.errors import UnknownObjectError
from pvp.grasping.planner import plan_grasp
from pvp.sim.scene import build_scene
from pvp.sim.sensors import SceneCamera


@pytest.fixture(scope="module")
def frame_and_objects():
    scene = build_scene()
    with SceneCamera(scene, np.random.default_rng(0)) as cam:
        frame = cam.capture()
    return frame, list(scene.objects.values()), scene


def test_plan_records_l_and_k_and_stays_on_the_query(frame_and_objects) -> None:
    frame, objects, scene = frame_and_objects
    plan = plan_grasp(frame, objects, "green plate", np.random.default_rng(1))
    assert plan.object_name == "green_plate"
    # Candidates are sampled on every plate; pruning to the green plate's mask drops the rest.
    assert 1 <= plan.num_pruned < plan.num_candidates
    # Within a few centimetres of the plate's top rim (the sensing errors are millimetres).
    pose = scene.object_pose("green_plate")
    top = pose[2, 3] + 0.11
    assert abs(plan.grasp[2, 3] - top) < 0.03
    assert abs(plan.grasp[1, 3] - pose[1, 3]) < 0.02
    # Pregrasp straight back along the approach axis.
    back = plan.grasp[:3, 3] - plan.pregrasp[:3, 3]
    np.testing.assert_allclose(back / np.linalg.norm(back), plan.grasp[:3, 2], atol=1e-9)


def test_plates_query_prunes_to_plates_only(frame_and_objects) -> None:
    frame, objects, _ = frame_and_objects
    plan = plan_grasp(frame, objects, "blue plate", np.random.default_rng(2))
    assert plan.object_name == "blue_plate"
    assert plan.num_pruned < plan.num_candidates  # other plates' candidates were pruned


def test_unknown_query_lists_the_scene(frame_and_objects) -> None:
    frame, objects, _ = frame_and_objects
    with pytest.raises(UnknownObjectError, match="green_plate"):
        plan_grasp(frame, objects, "purple teapot", np.random.default_rng(0))
