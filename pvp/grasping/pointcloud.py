"""Depth image -> world point cloud, per-object points, and surface normals.

Camera convention (MuJoCo): the camera looks along its local -z, +y is up in the image and +x
is right. Depth is metric distance along the optical axis. Pixel (u = column, v = row) with
depth d maps to the camera-frame point ``(x, y, z) = ((u - cx) d / f, -(v - cy) d / f, -d)``
with ``f = (H / 2) / tan(fovy / 2)``, ``cx = (W - 1) / 2``, ``cy = (H - 1) / 2``.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from pvp.errors import ConfigError

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics defined, as in MuJoCo, by image size and vertical field of view.

    Attributes:
        width: Image width W in pixels.
        height: Image height H in pixels.
        fovy_deg: Vertical field of view in degrees, in (0, 180).
    """

    width: int
    height: int
    fovy_deg: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ConfigError(f"image size must be positive, got {self.width}x{self.height}")
        if not 0.0 < self.fovy_deg < 180.0:
            raise ConfigError(f"fovy_deg must be in (0, 180), got {self.fovy_deg}")

    @property
    def focal(self) -> float:
        """Focal length in pixels (same for both axes: square pixels)."""
        return (self.height / 2.0) / np.tan(np.deg2rad(self.fovy_deg) / 2.0)

    @property
    def cx(self) -> float:
        """Principal point column."""
        return (self.width - 1) / 2.0

    @property
    def cy(self) -> float:
        """Principal point row."""
        return (self.height - 1) / 2.0


def _check_depth(depth: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    depth = np.asarray(depth)
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise ConfigError(
            f"depth image is {depth.shape}, intrinsics say {(intrinsics.height, intrinsics.width)}"
        )
    return depth


def drop_depth_discontinuities(depth: np.ndarray, jump: float) -> np.ndarray:
    """Depth with every pixel beside a discontinuity marked missing (0).

    A stereo camera's window straddles both surfaces at an edge and returns depths between
    them (flying pixels), which a planner would take for an obstacle. A pixel whose 3 x 3
    neighbourhood of valid depths spans more than ``jump`` metres sits at such an edge; both
    sides of the edge lose that one pixel, which a smooth surface never does.

    Args:
        depth: (H, W) metric depth; 0 or non-finite where there is none.
        jump: Largest depth range (m) within a 3 x 3 neighbourhood of one surface.
    """
    depth = np.asarray(depth, dtype=np.float32)
    valid = np.isfinite(depth) & (depth > 0.0)
    kernel = np.ones((3, 3), np.uint8)
    nearest_far = cv2.dilate(np.where(valid, depth, 0.0).astype(np.float32), kernel)
    nearest_near = cv2.erode(np.where(valid, depth, np.inf).astype(np.float32), kernel)
    edge = valid & (nearest_far - nearest_near > jump)
    return np.where(edge | ~valid, 0.0, depth).astype(np.float32)


def depth_to_points(
    depth: np.ndarray, intrinsics: CameraIntrinsics, cam_to_world: np.ndarray
) -> np.ndarray:
    """Back-project every pixel of a depth image to world coordinates.

    Args:
        depth: (H, W) metric depth along the optical axis.
        intrinsics: The camera's intrinsics.
        cam_to_world: (4, 4) camera pose in the world (MuJoCo camera frame).

    Returns:
        (H * W, 3) float64 world points in row-major pixel order, so that row ``v * W + u`` is
        pixel (u, v). Pixels with invalid depth (non-finite or <= 0) are NaN rather than dropped,
        which keeps the index aligned with the segmentation image.
    """
    depth = _check_depth(depth, intrinsics).astype(np.float64)
    h, w = depth.shape
    f = intrinsics.focal
    u = np.arange(w, dtype=np.float64)[None, :]
    v = np.arange(h, dtype=np.float64)[:, None]
    valid = np.isfinite(depth) & (depth > 0.0)
    d = np.where(valid, depth, np.nan)
    # Camera-frame points, (H, W) each.
    x = (u - intrinsics.cx) * d / f
    y = -(v - intrinsics.cy) * d / f
    z = -d
    cam = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    pose = np.asarray(cam_to_world, dtype=np.float64)
    return cam @ pose[:3, :3].T + pose[:3, 3]


def project_points(
    points: np.ndarray, intrinsics: CameraIntrinsics, cam_to_world: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project world points into the image (the inverse of :func:`depth_to_points`).

    Args:
        points: (N, 3) world points.
        intrinsics: The camera's intrinsics.
        cam_to_world: (4, 4) camera pose in the world.

    Returns:
        ``(u, v, depth)``, each (N,): sub-pixel column and row, and depth along the optical axis
        (<= 0 for points behind the camera, whose u and v are NaN).
    """
    pose = np.asarray(cam_to_world, dtype=np.float64)
    cam = (np.asarray(points, dtype=np.float64) - pose[:3, 3]) @ pose[:3, :3]
    d = -cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        safe = np.where(d > 0.0, d, np.nan)
        u = cam[:, 0] * intrinsics.focal / safe + intrinsics.cx
        v = -cam[:, 1] * intrinsics.focal / safe + intrinsics.cy
    return u, v, d


def object_points(
    depth: np.ndarray,
    seg: np.ndarray,
    ids: Iterable[int],
    intrinsics: CameraIntrinsics,
    cam_to_world: np.ndarray,
) -> dict[int, np.ndarray]:
    """World points of each requested object, invalid depth dropped.

    Args:
        depth: (H, W) metric depth.
        seg: (H, W) int object ids, -1 for background.
        ids: Object ids to extract.
        intrinsics: The camera's intrinsics.
        cam_to_world: (4, 4) camera pose in the world.

    Returns:
        ``{id: (N_id, 3) points}`` for every requested id (empty (0, 3) when it is not seen).
    """
    seg = np.asarray(seg)
    if seg.shape != (intrinsics.height, intrinsics.width):
        raise ConfigError(f"segmentation is {seg.shape}, depth is {np.shape(depth)}")
    points = depth_to_points(depth, intrinsics, cam_to_world)
    flat = seg.reshape(-1)
    valid = np.isfinite(points[:, 0])
    out: dict[int, np.ndarray] = {}
    for oid in ids:
        out[int(oid)] = points[(flat == oid) & valid]
    return out


def camera_position(cam_to_world: np.ndarray) -> np.ndarray:
    """The camera's optical centre in the world, (3,)."""
    return np.asarray(cam_to_world, dtype=np.float64)[:3, 3].copy()


def estimate_normals(
    points: np.ndarray,
    viewpoint: np.ndarray | None,
    k: int = 16,
    where: np.ndarray | None = None,
) -> np.ndarray:
    """Unit surface normals by PCA over each point's k nearest neighbours.

    The normal is the eigenvector of the neighbourhood covariance with the smallest
    eigenvalue, flipped to face ``viewpoint``. For surfaces seen by a camera that makes it
    the outward normal.

    Args:
        points: (N, 3) points, all finite.
        viewpoint: (3,) position the normals should face (the camera's position). ``None``
            orients them away from the cloud's centroid instead, which is outward for a
            complete cloud of a convex object (a fused or synthetic cloud, not one view).
        k: Neighbours per point, including the point itself (>= 3).
        where: (N,) bool, the points that need a normal; the others get NaN. Neighbours are
            still found among all points, so each normal is the one the whole cloud gives.

    Returns:
        (N, 3) unit normals; rows are NaN where fewer than 3 points exist in total.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    if k < 3:
        raise ConfigError(f"k must be >= 3 to fit a plane, got {k}")
    wanted = np.ones(n, dtype=bool) if where is None else np.asarray(where, dtype=bool)
    if wanted.shape != (n,):
        raise ConfigError(f"where must be ({n},) bool, got {wanted.shape}")
    normals = np.full((n, 3), np.nan)
    if n < 3 or not wanted.any():
        return normals
    centre = pts.mean(axis=0) if viewpoint is None else np.asarray(viewpoint, dtype=np.float64)
    normals[wanted] = _pca_normals(pts, pts[wanted], min(k, n), centre, viewpoint is None)
    return normals


def _pca_normals(
    cloud: np.ndarray, at: np.ndarray, k: int, centre: np.ndarray, outward: bool
) -> np.ndarray:
    """Normals at ``at`` from their k nearest neighbours in ``cloud``, facing ``centre``
    (or facing away from it when ``outward``)."""
    _, idx = cKDTree(cloud).query(at, k=k)
    nbrs = cloud[idx]  # (M, k, 3)
    centred = nbrs - nbrs.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", centred, centred)  # (M, 3, 3)
    _, vecs = np.linalg.eigh(cov)  # eigenvalues ascending
    normals = vecs[:, :, 0]
    to_view = at - centre if outward else centre - at
    flip = np.einsum("ni,ni->n", normals, to_view) < 0.0
    normals[flip] *= -1.0
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)
