"""The antipodal sampler on synthetic plates, boxes and cylinders; pruning; choosing."""

from __future__ import annotations

from dataclasses import replace
from functools import partial

import cv2
import numpy as np
import pytest

from pvp import se3
from pvp.errors import ConfigError, PvpError
from pvp.grasping import antipodal
from pvp.grasping.antipodal import (
    GraspSamplerConfig,
    NoGraspError,
    choose_grasp,
    prune_to_masks,
    sample_grasps,
)
from pvp.grasping.planner import PlannerConfig
from pvp.grasping.pointcloud import CameraIntrinsics, project_points
from pvp.sim.panda import hand_boxes

from .synthetic import box_cloud, cylinder_cloud, disc_cloud

RADIUS = 0.12
THICK = 0.018
CENTRE = np.array([0.5, 0.0, 0.25])


def _check_frames(poses: np.ndarray) -> None:
    rots = poses[:, :3, :3]
    np.testing.assert_allclose(
        rots @ rots.transpose(0, 2, 1), np.tile(np.eye(3), (len(rots), 1, 1)), atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.det(rots), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.cross(rots[:, :, 1], rots[:, :, 2]), rots[:, :, 0], atol=1e-9)


def _leaning_disc(lean_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A plate-like disc leaning ``lean_deg`` about y: its normal, points and normals."""
    axis = se3.rotvec_to_matrix(np.array([0.0, np.deg2rad(lean_deg), 0.0])) @ np.array([1.0, 0, 0])
    pts, nrm = disc_cloud(CENTRE, axis, RADIUS, THICK)
    return axis, pts, nrm


@pytest.mark.parametrize("lean_deg", [0.0, 11.0])
def test_plate_in_rack_gets_top_rim_grasps_across_its_faces(lean_deg: float) -> None:
    axis, pts, nrm = _leaning_disc(lean_deg)
    cfg = GraspSamplerConfig()
    cands = sample_grasps(pts, nrm, np.random.default_rng(0), cfg)
    assert len(cands) == cfg.num_candidates
    _check_frames(cands.poses)
    closing = cands.poses[:, :3, 1]
    approach = cands.poses[:, :3, 2]
    # Closing axis along the disc normal (either sign), within 15 degrees.
    assert np.abs(closing @ axis).min() > np.cos(np.deg2rad(15.0))
    assert cands.widths.max() <= cfg.max_width
    np.testing.assert_allclose(cands.widths, THICK, atol=1e-3)
    # From above, within the configured cone.
    assert (approach @ np.array([0.0, 0.0, -1.0])).min() >= np.cos(
        np.deg2rad(cfg.max_approach_angle_deg)
    ) - 1e-9
    # The TCP lies inside the disc's outline, within pad reach of the top rim.
    rel = cands.poses[:, :3, 3] - CENTRE
    in_plane = rel - np.outer(rel @ axis, axis)
    r = np.linalg.norm(in_plane, axis=1)
    # Near-tangent approaches on the sloping outline may sit a point spacing outside it.
    assert r.max() < RADIUS + 0.003
    assert r.min() > RADIUS - cfg.grasp_depth[1] - 0.004
    # Top region: the 20 degree approach cone reaches about 45 degrees round the rim.
    assert (rel[:, 2] > 0.3 * RADIUS).all()  # the top 35% of the disc's height
    assert np.median(rel[:, 2]) > 0.8 * RADIUS
    assert np.abs(rel @ axis).max() < 2e-3  # centred between the faces
    assert (np.diff(cands.scores) <= 0).all() and cands.scores.min() >= 0.0


@pytest.mark.parametrize("lean_deg", [0.0, 11.0])
def test_most_rim_grasps_put_the_whole_pad_on_the_plate(lean_deg: float) -> None:
    # A pad that overhangs the outline loses its first rows to any outward settling of the
    # hand, and TR then reads partial contact; the default depth keeps the pad's palm-side
    # end inside the outline, except on near-tangent approaches at the rim's sides.
    axis, pts, nrm = _leaning_disc(lean_deg)
    cfg = GraspSamplerConfig()
    cands = sample_grasps(pts, nrm, np.random.default_rng(0), cfg)
    palm_end = cands.poses[:, :3, 3] - cfg.pad_length / 2 * cands.poses[:, :3, 2]
    rel = palm_end - CENTRE
    r = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    assert np.mean(r < RADIUS) >= 2 / 3
    assert np.median(r) < RADIUS - 0.001


def test_box_grasps_span_its_width_from_above() -> None:
    pts, nrm = box_cloud(np.array([0.4, 0.1, 0.05]), np.array([0.05, 0.05, 0.10]))
    cands = sample_grasps(pts, nrm, np.random.default_rng(1))
    assert len(cands) > 50
    np.testing.assert_allclose(cands.widths, 0.05, atol=1.5e-3)
    tcp = cands.poses[:, :3, 3]
    assert (tcp[:, 2] < 0.10).all()
    assert np.median(tcp[:, 2]) > 0.10 - 0.012 - 0.01  # mostly from the top
    assert (np.abs(tcp[:, :2] - [0.4, 0.1]) <= 0.025 + 0.005).all()
    closing = cands.poses[:, :3, 1]
    # Horizontal closing, up to the chord tilt that contact_radius allows: atan(4 / 50).
    assert np.abs(closing[:, 2]).max() < np.sin(np.deg2rad(5.0))


def test_cylinder_grasps_are_diametral() -> None:
    pts, nrm = cylinder_cloud(np.array([0.3, -0.2, 0.0]), 0.03, 0.09)
    cands = sample_grasps(pts, nrm, np.random.default_rng(2))
    assert len(cands) > 20
    np.testing.assert_allclose(cands.widths, 0.06, atol=2e-3)
    centre_xy = cands.poses[:, :2, 3] - np.array([0.3, -0.2])
    assert np.linalg.norm(centre_xy, axis=1).max() < 5e-3  # chords within contact_radius


def test_object_wider_than_the_hand_gets_no_grasp() -> None:
    pts, nrm = box_cloud(np.array([0.4, 0.1, 0.05]), np.array([0.10, 0.10, 0.10]))
    assert len(sample_grasps(pts, nrm, np.random.default_rng(3))) == 0


def test_neighbour_in_the_finger_sweep_is_a_collision() -> None:
    a_pts, a_nrm = disc_cloud(CENTRE, np.array([1.0, 0, 0]), RADIUS, THICK)
    # A second, taller plate 4 cm away: the open (8 cm) hand would hit it, a fitted one not.
    b_pts, b_nrm = disc_cloud(CENTRE + [0.04, 0, 0.02], np.array([1.0, 0, 0]), RADIUS, THICK)
    pts = np.concatenate([a_pts, b_pts])
    nrm = np.concatenate([a_nrm, b_nrm])
    ids = np.r_[np.zeros(len(a_pts), int), np.ones(len(b_pts), int)]
    seeds = ids == 0
    wide = sample_grasps(pts, nrm, np.random.default_rng(4), None, ids, seeds)
    assert len(wide) == 0
    fit = sample_grasps(
        pts, nrm, np.random.default_rng(4), GraspSamplerConfig(opening="fit"), ids, seeds
    )
    assert len(fit) > 20 and (fit.object_ids == 0).all()
    np.testing.assert_allclose(fit.openings, fit.widths + 0.01)
    assert fit.openings.max() < 0.03


def _render_seg(
    clouds: list[np.ndarray], ids: list[int], intr: CameraIntrinsics, pose: np.ndarray
) -> np.ndarray:
    seg = np.full((intr.height, intr.width), -1, dtype=np.int32)
    for cloud, oid in zip(clouds, ids, strict=True):
        u, v, _ = project_points(cloud, intr, pose)
        mask = np.zeros(seg.shape, np.uint8)
        mask[np.rint(v).astype(int), np.rint(u).astype(int)] = 1
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
        seg[mask > 0] = oid
    return seg


def test_pruning_keeps_only_the_selected_object() -> None:
    axis = np.array([1.0, 0.0, 0.0])
    a_pts, a_nrm = disc_cloud(CENTRE, axis, RADIUS, THICK)
    b_pts, b_nrm = disc_cloud(CENTRE + [0.0, 0.3, 0.0], axis, 0.1, 0.015)
    pts = np.concatenate([a_pts, b_pts])
    nrm = np.concatenate([a_nrm, b_nrm])
    ids = np.r_[np.full(len(a_pts), 7), np.full(len(b_pts), 8)]
    cands = sample_grasps(pts, nrm, np.random.default_rng(5), None, ids)
    assert {7, 8} <= set(cands.object_ids.tolist())
    # A camera in front (+x) and above, looking back at the plates.
    look = se3.rotvec_to_matrix(np.array([0.0, np.deg2rad(90 - 25), 0.0]))
    cam = se3.make_pose(np.array([1.3, 0.15, 0.6]), look @ se3.rotvec_to_matrix([0, 0, np.pi / 2]))
    intr = CameraIntrinsics(160, 120, 60.0)
    u, v, d = project_points(pts, intr, cam)
    assert (d > 0).all() and u.min() > 0 and u.max() < 159 and v.min() > 0 and v.max() < 119
    seg = _render_seg([a_pts, b_pts], [7, 8], intr, cam)
    pruned = prune_to_masks(cands, seg, intr, cam, {7})
    assert 0 < len(pruned) < len(cands)
    assert (pruned.object_ids == 7).all()
    assert len(pruned) >= 0.9 * (cands.object_ids == 7).sum()
    assert len(prune_to_masks(cands, seg, intr, cam, {99})) == 0


def test_choose_grasp_offsets_pregrasp_along_approach() -> None:
    pts, nrm = disc_cloud(CENTRE, np.array([1.0, 0, 0]), RADIUS, THICK)
    cands = sample_grasps(pts, nrm, np.random.default_rng(6))
    grasp, pre = choose_grasp(cands, np.random.default_rng(7))
    assert any(np.array_equal(grasp, p) for p in cands.poses)
    np.testing.assert_allclose(pre[:3, :3], grasp[:3, :3])
    np.testing.assert_allclose(pre[:3, 3], grasp[:3, 3] - 0.10 * grasp[:3, 2], atol=1e-12)
    assert pre[2, 3] > grasp[2, 3] + 0.08  # approach from above: the pregrasp is higher
    picks = {int(np.random.default_rng(s).integers(len(cands))) for s in range(20)}
    assert len(picks) > 1
    with pytest.raises(NoGraspError):
        choose_grasp(cands.subset(np.zeros(len(cands), bool)), np.random.default_rng(0))


def test_occluded_thickness_lets_a_single_face_be_grasped() -> None:
    pts, nrm = disc_cloud(CENTRE, np.array([1.0, 0, 0]), RADIUS, THICK)
    front = nrm[:, 0] > 0.5  # the camera sees only the front face
    assert len(sample_grasps(pts[front], nrm[front], np.random.default_rng(8))) == 0
    cfg = GraspSamplerConfig(occluded_thickness=0.015)
    cands = sample_grasps(pts[front], nrm[front], np.random.default_rng(8), cfg)
    assert len(cands) > 50
    np.testing.assert_allclose(cands.widths, 0.015)
    assert np.abs(cands.poses[:, :3, 1] @ np.array([1.0, 0, 0])).min() > 0.999


def _leaning_plates_cloud(rng: np.random.Generator):
    """Three plates leaning 11 degrees, 4 cm apart, with noisy points and normals."""
    axis = se3.rotvec_to_matrix(np.array([0.0, np.deg2rad(11.0), 0.0])) @ np.array([1.0, 0, 0])
    clouds = [disc_cloud(CENTRE + [0.04 * k, 0.0, 0.0], axis, RADIUS, THICK) for k in range(3)]
    pts = np.concatenate([c[0] for c in clouds]) + rng.normal(0.0, 5e-4, (1, 3))
    pts = pts + rng.normal(0.0, 5e-4, pts.shape)
    nrm = np.concatenate([c[1] for c in clouds]) + rng.normal(0.0, 0.05, pts.shape)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    ids = np.concatenate([np.full(len(c[0]), k) for k, c in enumerate(clouds)])
    return pts, nrm, ids


@pytest.mark.parametrize(
    "case",
    ["plates", "plates, back faces hidden", "box", "cylinder"],
)
def test_the_first_stage_shortcuts_change_no_candidate(case: str, monkeypatch) -> None:
    """The batched first stage looks at few points (balls strung along the ray, and a probe
    of the depth bound). Against the exhaustive reference (one ball of the whole reach, no
    bound, every other seed checked in full) it must only save work: same candidates."""
    rng = np.random.default_rng(11)
    cfg = GraspSamplerConfig(num_candidates=400, max_attempts=1500)
    ids = None
    if case.startswith("plates"):
        pts, nrm, ids = _leaning_plates_cloud(rng)
        cfg = GraspSamplerConfig(num_candidates=400, max_attempts=1500, opening="fit")
        if "hidden" in case:
            front = nrm[:, 0] > 0.5
            pts, nrm, ids = pts[front], nrm[front], ids[front]
            cfg = GraspSamplerConfig(
                num_candidates=400, max_attempts=1500, opening="fit", occluded_thickness=0.015
            )
    elif case == "box":
        pts, nrm = box_cloud(np.array([0.4, 0.1, 0.05]), np.array([0.05, 0.05, 0.10]))
    else:
        pts, nrm = cylinder_cloud(np.array([0.3, -0.2, 0.0]), 0.03, 0.09)

    checked = {"n": 0}
    finish = antipodal._Sampler.finish

    def counted(self, early):
        checked["n"] += len(early.seeds)
        return finish(self, early)

    monkeypatch.setattr(antipodal._Sampler, "finish", counted)
    fast = sample_grasps(pts, nrm, np.random.default_rng(3), cfg, ids)
    fast_checks = checked["n"]
    checked["n"] = 0
    monkeypatch.setattr(antipodal, "_Sampler", partial(antipodal._Sampler, exhaustive=True))
    slow = sample_grasps(pts, nrm, np.random.default_rng(3), cfg, ids)
    assert len(fast) > 10
    assert len(fast) == len(slow)
    np.testing.assert_array_equal(fast.poses, slow.poses)
    np.testing.assert_array_equal(fast.scores, slow.scores)
    np.testing.assert_array_equal(fast.contacts, slow.contacts)
    assert checked["n"] > fast_checks  # the depth bound did reject seeds early


@pytest.mark.parametrize(
    "kwargs",
    [
        {"num_candidates": 0},
        {"max_width": -0.1},
        {"friction_coef": 0.0},
        {"grasp_depth": (0.02, 0.01)},
        {"max_approach_angle_deg": 120.0},
        {"approach_direction": (0.0, 0.0, 0.0)},
        {"opening": "wide"},
        {"occluded_thickness": 0.5},
        {"shallowest_depth": 0.05},
    ],
)
def test_bad_config_is_rejected(kwargs: dict) -> None:
    with pytest.raises(ConfigError) as info:
        GraspSamplerConfig(**kwargs)
    assert isinstance(info.value, PvpError)


def _in_hand_boxes(poses: np.ndarray, openings: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Per candidate: whether any of ``pts`` lies inside a finger body or the housing."""
    hits = np.zeros(len(poses), dtype=bool)
    for k, (pose, opening) in enumerate(zip(poses, openings, strict=True)):
        rel = (pts - pose[:3, 3]) @ pose[:3, :3]  # TCP-frame coordinates
        for box in hand_boxes():
            base = opening / 2 if box.on_finger else 0.0
            inside = (np.abs(rel[:, 0]) <= box.half_x) & (rel[:, 2] >= box.z[0])
            inside &= (rel[:, 2] <= box.z[1]) & (np.abs(rel[:, 1]) >= base + box.y[0])
            hits[k] |= (inside & (np.abs(rel[:, 1]) <= base + box.y[1])).any()
    return hits


def _plate_beside(apart: float, rise: float):
    """A 0.21 m plate (id 0) and another (id 1) ``apart`` m along x and ``rise`` m higher:
    the first plate's points, the second's, and the whole cloud's points, normals and ids."""
    axis = np.array([1.0, 0.0, 0.0])
    a_pts, a_nrm = disc_cloud(CENTRE, axis, 0.105, 0.012)
    b_pts, b_nrm = disc_cloud(CENTRE + [apart, 0.0, rise], axis, 0.105, 0.012)
    pts, nrm = np.concatenate([a_pts, b_pts]), np.concatenate([a_nrm, b_nrm])
    ids = np.r_[np.zeros(len(a_pts), int), np.ones(len(b_pts), int)]
    return a_pts, b_pts, pts, nrm, ids


@pytest.mark.parametrize(
    ("apart", "rise", "part"),
    [(0.038, 0.025, "a finger's body"), (0.06, 0.045, "the housing")],
)
def test_a_taller_neighbour_beside_the_fingertips_is_a_collision(apart, rise, part) -> None:
    """The fingertips clear a taller plate beside the grasped one, but a part of the hand
    behind them does not: the planner checks the whole hand at the opening it opens to."""
    _, b_pts, pts, nrm, ids = _plate_beside(apart, rise)
    planner = PlannerConfig().sampler
    tips_only = replace(planner, hand_boxes=())
    blind = sample_grasps(pts, nrm, np.random.default_rng(5), tips_only, ids, ids == 0)
    assert len(blind) > 0 and _in_hand_boxes(blind.poses, blind.openings, b_pts).any()
    cands = sample_grasps(pts, nrm, np.random.default_rng(5), planner, ids, ids == 0)
    assert not _in_hand_boxes(cands.poses, cands.openings, b_pts).any()


def test_the_hand_check_leaves_grasps_beside_a_neighbour_of_the_same_height() -> None:
    _, _, pts, nrm, ids = _plate_beside(0.04, 0.0)
    planner = PlannerConfig().sampler
    cands = sample_grasps(pts, nrm, np.random.default_rng(6), planner, ids, ids == 0)
    # Most seeds pass: near the rim's sides a deep hand reaches the neighbour and is rejected.
    assert len(cands) >= 0.75 * planner.num_candidates
    np.testing.assert_allclose(cands.openings, cands.widths + planner.width_clearance)


def _depth_past_outline(poses: np.ndarray, openings: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Per candidate: how far (m) the TCP lies past the first of ``pts`` met along its
    approach inside the open hand's slab (the sampler's outline)."""
    cfg = GraspSamplerConfig()
    depths = np.empty(len(poses))
    for k, (pose, opening) in enumerate(zip(poses, openings, strict=True)):
        rel = (pts - pose[:3, 3]) @ pose[:3, :3]
        slab = np.abs(rel[:, 0]) <= cfg.pad_width / 2
        slab &= np.abs(rel[:, 1]) <= opening / 2 + cfg.finger_thickness
        depths[k] = -rel[slab, 2].min()
    return depths


def test_beside_a_taller_neighbour_the_hand_stops_shallower_where_the_housing_clears() -> None:
    # The neighbour's top stands 35 mm above the grasped plate's: the housing, 44 mm behind
    # the TCP, sits on it at the default depth and clears it 8-10 mm past the outline.
    a_pts, b_pts, pts, nrm, ids = _plate_beside(0.04, 0.035)
    planner = PlannerConfig().sampler
    deep_only = replace(planner, shallowest_depth=None)
    fixed = sample_grasps(pts, nrm, np.random.default_rng(5), deep_only, ids, ids == 0)
    cands = sample_grasps(pts, nrm, np.random.default_rng(5), planner, ids, ids == 0)
    assert len(cands) > 1.4 * len(fixed)
    assert not _in_hand_boxes(cands.poses, cands.openings, b_pts).any()
    depths = _depth_past_outline(cands.poses, cands.openings, a_pts)
    lo, hi = planner.shallowest_depth, planner.grasp_depth[1]
    assert depths.min() >= lo - 1e-6 and depths.max() <= hi + 1e-6
    assert np.mean(depths < planner.grasp_depth[0]) > 0.15


def test_with_nothing_in_the_way_the_hand_goes_the_sampled_depth() -> None:
    axis, pts, nrm = _leaning_disc(11.0)
    planner = PlannerConfig().sampler
    cands = sample_grasps(pts, nrm, np.random.default_rng(2), planner)
    depths = _depth_past_outline(cands.poses, cands.openings, pts)
    assert len(cands) == planner.num_candidates
    assert depths.min() >= planner.grasp_depth[0] - 1e-6
    assert depths.max() <= planner.grasp_depth[1] + 1e-6


def test_outline_cell_keys_are_equal_exactly_when_id_and_cell_are() -> None:
    rng = np.random.default_rng(7)
    ids = rng.integers(-1, 5, 3000)
    cell = rng.integers(-40, 40, (3000, 2))
    keys = antipodal._cell_keys(ids, cell)
    triples = np.stack([ids, cell[:, 0], cell[:, 1]], axis=1)
    _, by_triple = np.unique(triples, axis=0, return_inverse=True)
    _, by_key = np.unique(keys, return_inverse=True)
    # The same partition of the points: each key group is one triple group and back.
    pairs = np.unique(np.stack([by_triple.reshape(-1), by_key.reshape(-1)], axis=1), axis=0)
    assert len(pairs) == len(np.unique(by_triple)) == len(np.unique(by_key))
