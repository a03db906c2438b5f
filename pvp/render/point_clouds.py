"""The rack's point cloud as rendered and as the scene camera senses it, side by side."""

from __future__ import annotations

import io

import numpy as np

from pvp.grasping.pointcloud import CameraIntrinsics, depth_to_points

BACKGROUND_GREY = (0.55, 0.55, 0.55)


def cloud_comparison(
    ideal: np.ndarray,
    sensed: np.ndarray,
    segmentation: np.ndarray,
    colours: list[tuple],
    fovy_deg: float,
    true_pose: np.ndarray,
    believed_pose: np.ndarray,
    bounds: tuple[tuple[float, float], tuple[float, float], tuple[float, float]],
    title: str,
) -> np.ndarray:
    """Top views of two point clouds of one capture: the ideal depth from the true camera
    pose, and the sensed depth from the calibrated (believed) pose the planner uses.

    Args:
        ideal: (H, W) rendered depth.
        sensed: (H, W) the depth model's output (0: no depth).
        segmentation: (H, W) object index, -1 for the background (drawn grey).
        colours: RGBA per object index.
        fovy_deg: The camera's vertical field of view.
        true_pose: (4, 4) the camera's true pose.
        believed_pose: (4, 4) its pose as calibrated.
        bounds: World (x, y, z) ranges of the points drawn, metres.
        title: Title of the sensed view.

    Returns:
        An RGB uint8 picture.
    """
    h, w = ideal.shape
    intrinsics = CameraIntrinsics(w, h, fovy_deg)
    clouds = [
        (depth_to_points(ideal, intrinsics, true_pose), "ideal depth, true pose"),
        (depth_to_points(sensed, intrinsics, believed_pose), title),
    ]
    rgb = _point_colours(segmentation.reshape(-1), colours)
    return _draw(clouds, rgb, bounds, holes=int((sensed <= 0).sum()))


def _point_colours(ids: np.ndarray, colours: list[tuple]) -> np.ndarray:
    palette = np.array([c[:3] for c in colours] + [BACKGROUND_GREY], dtype=float)
    return palette[np.where(ids >= 0, ids, len(colours))]


def _draw(clouds, rgb: np.ndarray, bounds, holes: int) -> np.ndarray:
    """Both clouds seen from above, the camera to the right (+x), in one figure."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    (x0, x1), (y0, y1), (z0, z1) = bounds
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.4), dpi=100, sharex=True, sharey=True)
    try:
        for ax, (points, label) in zip(axes, clouds, strict=True):
            x, y, z = points.T
            keep = (x > x0) & (x < x1) & (y > y0) & (y < y1) & (z > z0) & (z < z1)
            order = np.argsort(z[keep])  # higher points drawn last, over the table
            ax.scatter(y[keep][order], x[keep][order], s=1.0, c=rgb[keep][order], lw=0)
            ax.set_title(f"{label}: {int(keep.sum())} points")
            ax.set_xlabel("world y (m)")
            ax.set_aspect("equal")
        axes[0].set_ylabel("world x (m); the camera looks from +x, +y")
        fig.suptitle(f"The rack from above ({holes} pixels of the sensed image have no depth)")
        fig.tight_layout()
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png")
    finally:
        plt.close(fig)
    import cv2

    png = np.frombuffer(buffer.getvalue(), dtype=np.uint8)
    return cv2.imdecode(png, cv2.IMREAD_COLOR)[..., ::-1].copy()
