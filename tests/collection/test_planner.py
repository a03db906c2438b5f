"""Grasp planning on the real scene camera: query -> L candidates -> K on the masks -> one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pvp.errors import UnknownObjectError
from pvp.grasping import planner
from pvp.grasping.antipodal import GraspCandidates, NoGraspError
from pvp.grasping.planner import plan_grasp
from pvp.grasping.pointcloud import (
    CameraIntrinsics,
    camera_position,
    depth_to_points,
    drop_depth_discontinuities,
    estimate_normals,
)
from pvp.sim.depth_model import stereo_depth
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
    # Candidates are sampled on the green plate; pruning keeps those whose contacts land on it.
    assert 1 <= plan.num_pruned <= plan.num_candidates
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
    assert plan.num_pruned <= plan.num_candidates


def test_grasps_are_seeded_on_the_selected_objects_only(frame_and_objects, monkeypatch) -> None:
    frame, objects, _ = frame_and_objects
    seen = []

    def sample(points, normals, rng, cfg, ids, seed_mask):
        seen.append(set(np.unique(ids[seed_mask]).tolist()))
        return real(points, normals, rng, cfg, ids, seed_mask)

    real = planner.sample_grasps
    monkeypatch.setattr(planner, "sample_grasps", sample)
    plan_grasp(frame, objects, "red plate", np.random.default_rng(3))
    assert seen == [{frame.object_names.index("red_plate")}]


@pytest.mark.parametrize("query", ["red plate", "plates"])
def test_normals_on_the_selected_objects_alone_plan_the_same_grasp(
    frame_and_objects, monkeypatch, query
) -> None:
    frame, objects, _ = frame_and_objects
    partial = plan_grasp(frame, objects, query, np.random.default_rng(3))

    def everywhere(points, viewpoint, k, where=None):
        return real(points, viewpoint, k)

    real = planner.estimate_normals
    monkeypatch.setattr(planner, "estimate_normals", everywhere)
    full = plan_grasp(frame, objects, query, np.random.default_rng(3))
    assert (partial.num_candidates, partial.num_pruned) == (full.num_candidates, full.num_pruned)
    np.testing.assert_array_equal(partial.grasp, full.grasp)
    assert partial.score == full.score


def test_the_red_plate_seen_edge_on_by_the_stereo_camera_is_graspable() -> None:
    # The thinnest rim, nearly edge-on to the camera: flying pixels along it used to read as
    # obstacles in the hand's way, and seeds spread over every plate left it few candidates.
    scene = build_scene()
    with SceneCamera(scene, np.random.default_rng(0), np.random.default_rng(1)) as cam:
        for k in range(3):
            plan = plan_grasp(
                cam.capture(rgb=False),
                list(scene.objects.values()),
                "red plate",
                np.random.default_rng(k),
            )
            assert plan.object_name == "red_plate"


def _face_errors(frame, scene, name: str) -> np.ndarray:
    """Degrees between the estimated normals of a plate's sensed points and its true normal."""
    h, w = frame.depth.shape
    points = depth_to_points(
        drop_depth_discontinuities(frame.depth, 0.02),
        CameraIntrinsics(w, h, frame.fovy_deg),
        frame.cam_to_world,
    )
    seg = frame.segmentation.reshape(-1)
    keep = np.isfinite(points[:, 0]) & (points[:, 2] > 0.02)
    points, seg = points[keep], seg[keep]
    normals = estimate_normals(points, camera_position(frame.cam_to_world), 16)
    own = seg == frame.object_names.index(name)
    cos = np.abs(normals[own] @ scene.object_pose(name)[:3, 2])
    return np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))


def test_the_scene_camera_sees_every_plates_face_and_plans_across_it(frame_and_objects) -> None:
    # From the rack's middle the camera saw the backs of the plates right of it nearly edge-on
    # (the red and wheat-straw plates' normals 50-75 degrees off, no grasp on ideal depth).
    frame, objects, scene = frame_and_objects
    for k, name in enumerate(n for n, o in scene.objects.items() if o.movable):
        assert np.median(_face_errors(frame, scene, name)) < 25.0, name
        plan = plan_grasp(frame, objects, name, np.random.default_rng(k))
        closing = abs(plan.grasp[:3, 1] @ scene.object_pose(name)[:3, 2])
        assert np.degrees(np.arccos(min(closing, 1.0))) < 25.0, name


def test_pixels_beside_a_depth_discontinuity_are_dropped_and_smooth_surfaces_kept() -> None:
    from tests.sim.test_depth_model import FOCAL, NOISELESS, _box_before_wall, _tilted_plane

    depth, rows, cols = _box_before_wall()
    sensed = stereo_depth(depth, FOCAL, NOISELESS, np.random.default_rng(0))
    flying = (sensed > 0.6 + 1e-3) & (sensed < 1.0 - 1e-3)
    assert flying.any()
    cleaned = drop_depth_discontinuities(sensed, 0.02)
    assert not ((cleaned > 0.6 + 1e-3) & (cleaned < 1.0 - 1e-3)).any()
    assert (cleaned[rows.start + 3 : rows.stop - 3, cols.start + 3 : cols.stop - 3] > 0).all()
    steep = _tilted_plane(60.0)[100:260, 200:280]  # one surface, 60 degrees off the view
    np.testing.assert_array_equal(drop_depth_discontinuities(steep, 0.02), steep)


def test_unknown_query_lists_the_scene(frame_and_objects) -> None:
    frame, objects, _ = frame_and_objects
    with pytest.raises(UnknownObjectError, match="green_plate"):
        plan_grasp(frame, objects, "purple teapot", np.random.default_rng(0))


def test_the_default_frame_is_the_stereo_cameras_with_holes(frame_and_objects) -> None:
    frame, _, scene = frame_and_objects
    assert scene.config.camera.depth_model == "stereo"
    assert (frame.depth == 0).mean() > 0.01  # shadows, thin tines, the left band


@pytest.mark.parametrize("missing", [0.0, np.nan, np.inf])
def test_invalid_depth_is_missing_never_a_point_at_the_camera(frame_and_objects, missing) -> None:
    frame, objects, scene = frame_and_objects
    green = frame.object_names.index("green_plate")
    depth = frame.depth.copy()
    depth[frame.segmentation == green] = missing
    blind = dataclasses.replace(frame, depth=depth)
    # Read as depth zero, the plate's pixels would be points at the camera's centre, well
    # above the table, and the planner would plan on them.
    with pytest.raises(NoGraspError, match="does not see 'green plate'"):
        plan_grasp(blind, objects, "green plate", np.random.default_rng(1))
    # With half the plate missing the grasp still lands on the plate's rim (its radius is
    # 11 cm), not at the camera.
    half = frame.depth.copy()
    rows, cols = np.nonzero(frame.segmentation == green)
    left = cols < np.median(cols)
    half[rows[left], cols[left]] = missing
    plan = plan_grasp(
        dataclasses.replace(frame, depth=half), objects, "green plate", np.random.default_rng(1)
    )
    centre = scene.object_pose("green_plate")[:3, 3]
    assert np.linalg.norm(plan.grasp[:3, 3] - centre) < 0.11 + 0.02


def _candidates_at(xs: list[float]):
    """Grasps from above on the x-z plane's top rim, their TCPs at the given x, x axis +x."""
    poses = np.repeat(np.eye(4)[None], len(xs), axis=0)
    poses[:, 0, 3] = xs
    poses[:, 2, 3] = 0.13
    n = len(xs)
    return GraspCandidates(
        poses, np.full(n, 0.01), np.ones(n), np.zeros((n, 2, 3)), np.zeros(n, dtype=np.int64),
        np.full(n, 0.036),
    )  # fmt: skip


def test_balance_is_judged_from_the_seen_extent_not_the_mean_of_a_partly_hidden_plate() -> None:
    # A 0.28 m plate in the x-z plane with its lower -x quarter hidden (by the rack, say):
    # the seen points' mean lies 20 mm towards +x of the centre, their extent does not.
    r = np.sqrt(np.linspace(0.0, 1.0, 60))[:, None] * 0.14
    phi = np.linspace(0.0, 2 * np.pi, 120, endpoint=False)[None, :]
    x, z = (r * np.cos(phi)).ravel(), (r * np.sin(phi)).ravel()
    seen = ~((x < 0) & (z < 0))
    points = np.column_stack([x[seen], np.zeros(seen.sum()), z[seen]])
    assert points[:, 0].mean() > 0.015
    ids = np.zeros(len(points), dtype=np.int64)
    kept = planner._balanced(_candidates_at([0.0, 0.045, -0.02]), points, ids, 0.03)
    np.testing.assert_allclose(kept.poses[:, 0, 3], [0.0, -0.02])


def test_planned_grasps_pass_near_each_plates_true_centre_along_the_rim(
    frame_and_objects,
) -> None:
    frame, objects, scene = frame_and_objects
    limit = planner.PlannerConfig().max_balance_offset
    for name in ("green_plate", "blue_plate", "red_plate", "wheat_straw_plate"):
        centre = scene.object_pose(name)[:3, 3]
        for seed in range(4):
            plan = plan_grasp(frame, objects, name, np.random.default_rng(seed))
            along_rim = plan.grasp[:3, 0]
            offset = abs(float(along_rim @ (centre - plan.grasp[:3, 3])))
            assert offset <= limit + 0.008, (name, seed, offset)  # the extent's few mm of error
