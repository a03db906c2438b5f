"""Back-projection, projection and normals on synthetic depth images."""

from __future__ import annotations

import numpy as np
import pytest

from pvp import se3
from pvp.errors import ConfigError
from pvp.grasping.pointcloud import (
    CameraIntrinsics,
    camera_position,
    depth_to_points,
    estimate_normals,
    object_points,
    project_points,
)

INTR = CameraIntrinsics(width=64, height=48, fovy_deg=60.0)


def _looking_down(height: float) -> np.ndarray:
    """A camera at (0.1, -0.2, height) looking straight down (camera -z = world -z)."""
    return se3.make_pose(np.array([0.1, -0.2, height]))


def _tilted_camera() -> np.ndarray:
    rot = se3.rotvec_to_matrix(np.array([0.4, -0.3, 0.2]))
    return se3.make_pose(np.array([0.3, 0.1, 1.2]), rot)


def test_focal_matches_fovy() -> None:
    assert INTR.focal == pytest.approx(24.0 / np.tan(np.deg2rad(30.0)))
    assert (INTR.cx, INTR.cy) == (31.5, 23.5)


def test_invalid_intrinsics_rejected() -> None:
    with pytest.raises(ConfigError):
        CameraIntrinsics(0, 10, 45.0)
    with pytest.raises(ConfigError):
        CameraIntrinsics(10, 10, 180.0)


def test_plane_at_known_depth_is_recovered() -> None:
    depth = np.full((48, 64), 0.75, dtype=np.float32)
    pts = depth_to_points(depth, INTR, _looking_down(1.0))
    assert pts.shape == (48 * 64, 3)
    np.testing.assert_allclose(pts[:, 2], 0.25, atol=1e-6)
    # Pixel (u, v) = (cx, cy) would be the optical axis; the image's top row lies at +y.
    top_left = pts[0]
    assert top_left[0] < 0.1 and top_left[1] > -0.2
    # Half the vertical extent equals d * tan(fovy/2) * (H-1)/H.
    half_h = 0.75 * np.tan(np.deg2rad(30.0)) * (23.5 / 24.0)
    assert top_left[1] - (-0.2) == pytest.approx(half_h, abs=1e-6)


def test_project_inverts_backprojection_for_any_pose() -> None:
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 2.0, size=(48, 64)).astype(np.float32)
    pose = _tilted_camera()
    pts = depth_to_points(depth, INTR, pose)
    u, v, d = project_points(pts, INTR, pose)
    vv, uu = np.mgrid[0:48, 0:64]
    np.testing.assert_allclose(u, uu.reshape(-1), atol=1e-6)
    np.testing.assert_allclose(v, vv.reshape(-1), atol=1e-6)
    np.testing.assert_allclose(d, depth.reshape(-1), atol=1e-6)


def test_invalid_depth_is_nan_and_dropped_per_object() -> None:
    depth = np.full((48, 64), 1.0, dtype=np.float32)
    depth[0, 0] = 0.0
    depth[0, 1] = np.inf
    seg = np.full((48, 64), -1, dtype=np.int32)
    seg[:10, :10] = 3
    seg[20:, 20:30] = 5
    pts = depth_to_points(depth, INTR, _looking_down(1.0))
    assert np.isnan(pts[0]).all() and np.isnan(pts[1]).all()
    assert np.isfinite(pts[2:]).all()
    per = object_points(depth, seg, [3, 5, 9], INTR, _looking_down(1.0))
    assert len(per[3]) == 100 - 2
    assert len(per[5]) == 28 * 10
    assert per[9].shape == (0, 3)


def test_normals_of_a_tilted_plane_face_the_camera() -> None:
    pose = _tilted_camera()
    # A plane through p0 with normal n, rendered analytically: ray-plane intersection.
    n = np.array([0.2, -0.1, 1.0])
    n /= np.linalg.norm(n)
    p0 = np.array([0.3, 0.1, 0.2])
    vv, uu = np.mgrid[0:48, 0:64]
    rays_cam = np.stack(
        [(uu - INTR.cx) / INTR.focal, -(vv - INTR.cy) / INTR.focal, -np.ones_like(uu, float)],
        axis=-1,
    ).reshape(-1, 3)
    rays = rays_cam @ pose[:3, :3].T
    origin = camera_position(pose)
    t = ((p0 - origin) @ n) / (rays @ n)
    depth = t.reshape(48, 64).astype(np.float64)  # depth = t since the ray's cam z is -1
    pts = depth_to_points(depth, INTR, pose)
    np.testing.assert_allclose((pts - p0) @ n, 0.0, atol=1e-9)
    normals = estimate_normals(pts, origin, k=12)
    facing = n if n @ (origin - p0) > 0 else -n
    cosines = normals @ facing
    assert cosines.min() > 1.0 - 1e-9
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)


def test_normals_without_viewpoint_point_outward_on_a_sphere() -> None:
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(2000, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    normals = estimate_normals(0.05 * dirs + np.array([1.0, 2.0, 0.5]), None, k=10)
    assert np.median(np.einsum("ni,ni->n", normals, dirs)) > 0.99


@pytest.mark.parametrize("viewpoint", [np.array([0.0, 0.0, 2.0]), None])
def test_normals_asked_for_some_points_are_the_whole_clouds_normals_there(viewpoint) -> None:
    rng = np.random.default_rng(4)
    # Two touching clusters, so the chosen points' neighbourhoods reach into the other one.
    pts = np.concatenate([rng.normal(0.0, 0.02, (400, 3)), rng.normal(0.03, 0.02, (400, 3))])
    where = rng.random(len(pts)) < 0.3
    everywhere = estimate_normals(pts, viewpoint, k=12)
    some = estimate_normals(pts, viewpoint, k=12, where=where)
    np.testing.assert_array_equal(some[where], everywhere[where])
    assert np.isnan(some[~where]).all()


def test_normals_where_must_name_every_point() -> None:
    pts = np.random.default_rng(5).normal(size=(20, 3))
    with pytest.raises(ConfigError, match="where must be"):
        estimate_normals(pts, None, where=np.ones(19, dtype=bool))
