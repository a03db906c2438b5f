"""The stereo depth model's laws: error ~ z^2, correlated over the window, flying pixels at
edges, holes in the right imager's shadow, on grazing surfaces and on thin structures; the
models' names, as configs take them and as stored scenes are read."""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from pvp.errors import ConfigError
from pvp.grasping.pointcloud import CameraIntrinsics, depth_to_points, estimate_normals
from pvp.sim.config import DEPTH_MODELS, CameraConfig, SceneConfig, StereoConfig
from pvp.sim.config_json import scene_from_json
from pvp.sim.depth_model import focal_length, stereo_depth

W, H, FOVY = 480, 360, 55.0  # the scene camera's image
FOCAL = focal_length(H, FOVY)
CFG = StereoConfig()
NOISELESS = dataclasses.replace(CFG, subpixel_sigma=0.0)
# The matcher's window on the rendered grid: 7 sensor pixels are 5.7 rendered ones here.
WINDOW = CFG.window * FOCAL / CFG.sensor_focal
BOX = 5  # the nearest odd box to it


def _plane(z: float) -> np.ndarray:
    return np.full((H, W), z, dtype=np.float32)


def _tilted_plane(incidence_deg: float, z0: float = 0.8) -> np.ndarray:
    """Depth of a plane through (0, 0, z0) whose normal is ``incidence_deg`` off the axis,
    tilted about the image's vertical axis (columns far left of centre see it from behind:
    only the centre's depth means anything)."""
    a = np.deg2rad(incidence_deg)
    normal = np.array([np.sin(a), 0.0, np.cos(a)])
    x = (np.arange(W) - (W - 1) / 2) / FOCAL
    ray_dot = normal[0] * x + normal[2]  # normal . (x, y, 1), the same on every row
    return np.tile((normal[2] * z0 / ray_dot)[None, :], (H, 1)).astype(np.float32)


def test_depth_error_grows_with_the_square_of_distance():
    distances = np.array([0.4, 0.7, 1.0, 1.5])
    stds = []
    for i, z in enumerate(distances):
        sensed = stereo_depth(_plane(z), FOCAL, CFG, np.random.default_rng(i))
        inner = sensed[10:-10, 60:-10]  # clear of the left band the right imager misses
        assert (inner > 0).all()
        stds.append(np.std(inner - z))
    exponent = np.polyfit(np.log(distances), np.log(stds), 1)[0]
    assert exponent == pytest.approx(2.0, abs=0.05)
    # Intel's RMS error law: z^2 * subpixel / (f * B), f the imagers' own focal length (not
    # the rendered image's): 1.8 mm at 0.7 m.
    predicted = distances**2 * CFG.subpixel_sigma / (CFG.sensor_focal * CFG.baseline)
    np.testing.assert_allclose(stds, predicted, rtol=0.06)


def test_disparity_error_is_shared_over_the_matching_window():
    z = 1.0
    errs = []
    for seed in range(3):
        sensed = stereo_depth(_plane(z), FOCAL, CFG, np.random.default_rng(seed))
        errs.append((sensed - z)[10:-10, 40:-10])
    err = np.concatenate(errs)
    err = err - err.mean()
    for lag in range(0, 10):
        corr = (err[:, : err.shape[1] - lag] * err[:, lag:]).mean() / err.var()
        # the average of a w x w box over white noise: correlation 1 - lag / w, zero beyond
        assert corr == pytest.approx(max(0.0, 1 - lag / BOX), abs=0.03), lag


def _normal_spread(depth: np.ndarray, k: int) -> float:
    """Median angle (degrees) of PCA normals over k neighbours from the true normal (+z)."""
    intrinsics = CameraIntrinsics(W, H, FOVY)
    crop = np.zeros_like(depth)
    crop[120:240, 180:300] = depth[120:240, 180:300]  # a central patch of the plane
    pts = depth_to_points(crop, intrinsics, np.eye(4))
    pts = pts[np.isfinite(pts[:, 0])]
    normals = estimate_normals(pts, np.zeros(3), k=k)
    return float(np.degrees(np.median(np.arccos(np.clip(normals[:, 2], -1, 1)))))


def test_normals_keep_the_spread_of_errors_shared_over_the_window():
    z = 0.8
    stereo = stereo_depth(_plane(z), FOCAL, CFG, np.random.default_rng(0))
    sigma = float(np.std(stereo[10:-10, 60:-10] - z))
    independent = _plane(z) + np.random.default_rng(1).normal(0, sigma, (H, W)).astype(np.float32)
    # Independent errors of the same size average out as a normal takes in more neighbours;
    # errors shared over the matching window tilt a patch of that size together, so they
    # average out only over many windows: by about the window's area less.
    for k, ratio in ((64, 2.0), (128, 3.0)):
        assert _normal_spread(stereo, k) > ratio * _normal_spread(independent, k), k


def _box_before_wall(width_px: int = 60) -> tuple[np.ndarray, slice, slice]:
    depth = _plane(1.0)
    rows, cols = slice(140, 220), slice(240 - width_px // 2, 240 + width_px // 2)
    depth[rows, cols] = 0.6
    return depth, rows, cols


def test_flying_pixels_lie_between_foreground_and_background():
    depth, rows, cols = _box_before_wall()
    sensed = stereo_depth(depth, FOCAL, NOISELESS, np.random.default_rng(0))
    right_edge = sensed[170, cols.stop - 1 : cols.stop + 1]  # no shadow on this side
    assert ((right_edge > 0.6 + 1e-3) & (right_edge < 1.0 - 1e-3)).all(), right_edge
    np.testing.assert_allclose(sensed[170, cols.start + 5 : cols.stop - 5], 0.6, rtol=1e-5)
    np.testing.assert_allclose(sensed[170, cols.stop + 2 : cols.stop + 40], 1.0, rtol=1e-5)


def test_holes_fall_in_the_shadow_left_of_a_near_box_only():
    depth, rows, cols = _box_before_wall()
    sensed = stereo_depth(depth, FOCAL, NOISELESS, np.random.default_rng(0))
    # The right imager, B to the right, sees the wall f B (1/0.6 - 1/1.0) pixels less far
    # to the left of the box: 11.5 pixels.
    width = FOCAL * CFG.baseline * (1 / 0.6 - 1 / 1.0)
    row = sensed[170]
    holes = np.flatnonzero(row[cols.start - 30 : cols.stop + 30] == 0) + cols.start - 30
    assert holes.max() < cols.start  # all on the left
    assert holes.min() == pytest.approx(cols.start - width, abs=1.0)
    assert len(holes) == pytest.approx(width, abs=1.0)
    assert (row[cols.stop : cols.stop + 30] > 0).all()
    # Above and below the box the wall is seen by both imagers.
    assert (sensed[rows.start - 20, cols.start - 30 : cols.stop + 30] > 0).all()


def test_the_right_imager_misses_a_band_at_the_left_border():
    sensed = stereo_depth(_plane(1.0), FOCAL, NOISELESS, np.random.default_rng(0))
    band = FOCAL * CFG.baseline / 1.0  # columns whose match falls left of the right image
    assert (sensed[:, : int(band)] == 0).all()
    assert (sensed[:, int(band) + 1 :] > 0).all()


@pytest.mark.parametrize(("incidence", "seen"), [(30.0, True), (70.0, True), (85.0, False)])
def test_grazing_surfaces_return_no_depth(incidence, seen):
    sensed = stereo_depth(_tilted_plane(incidence), FOCAL, NOISELESS, np.random.default_rng(0))
    centre = sensed[100:260, 236:244]  # where the view ray is within a degree of the axis
    assert (centre > 0).all() if seen else (centre == 0).all()


@pytest.mark.parametrize(("width_px", "seen"), [(4, False), (5, False), (6, True), (20, True)])
def test_structures_narrower_than_the_window_return_no_depth(width_px, seen):
    assert 5 < WINDOW < 6
    depth, rows, cols = _box_before_wall(width_px)
    sensed = stereo_depth(depth, FOCAL, NOISELESS, np.random.default_rng(0))
    assert bool((sensed[170, cols] > 0).any()) is seen


def test_the_window_is_seven_of_the_sensors_own_pixels_whatever_the_rendered_grid():
    # Rendered at twice the imagers' focal length, a structure needs 14 rendered pixels.
    fine = 2.0 * CFG.sensor_focal
    for width_px, seen in ((12, False), (16, True)):
        depth = _plane(1.0)
        depth[140:220, 240 : 240 + width_px] = 0.6
        sensed = stereo_depth(depth, fine, NOISELESS, np.random.default_rng(0))
        assert bool((sensed[170, 240 : 240 + width_px] > 0).any()) is seen, width_px


def test_the_same_generator_state_gives_the_same_depth():
    depth, _, _ = _box_before_wall()
    a = stereo_depth(depth, FOCAL, CFG, np.random.default_rng(5))
    b = stereo_depth(depth, FOCAL, CFG, np.random.default_rng(5))
    c = stereo_depth(depth, FOCAL, CFG, np.random.default_rng(6))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_stereo_is_the_default_and_a_bad_model_is_one_line():
    assert CameraConfig().depth_model == "stereo"
    assert SceneConfig().camera.depth_model == "stereo"
    with pytest.raises(ConfigError, match="choose one of ideal, pixel-noise, stereo") as info:
        CameraConfig(depth_model="lidar")
    assert "\n" not in str(info.value)
    with pytest.raises(ConfigError, match="odd"):
        StereoConfig(window=6)


def test_the_per_pixel_noise_model_is_named_pixel_noise_and_gaussian_is_refused_in_one_line():
    assert DEPTH_MODELS == ("ideal", "pixel-noise", "stereo")
    assert CameraConfig(depth_model="pixel-noise").depth_model == "pixel-noise"
    with pytest.raises(ConfigError, match="unknown depth model 'gaussian'") as info:
        CameraConfig(depth_model="gaussian")
    assert "\n" not in str(info.value)


def test_a_stored_scene_whose_depth_model_is_gaussian_reads_as_pixel_noise():
    scene = SceneConfig(camera=CameraConfig(depth_model="pixel-noise", depth_noise=0.003))
    stored = json.loads(json.dumps(dataclasses.asdict(scene)))  # as a dataset stores it
    stored["camera"]["depth_model"] = "gaussian"
    assert scene_from_json(stored) == scene
    for model in DEPTH_MODELS:  # the models' own names read as themselves
        stored["camera"]["depth_model"] = model
        assert scene_from_json(stored).camera.depth_model == model


# ----- a rendered scene: a box in front of a wall, seen by both imagers -----------------------
BOX_WALL_XML = f"""
<mujoco>
  <visual><map znear="0.01" zfar="50"/></visual>
  <worldbody>
    <geom type="box" size="2 2 0.01" pos="0 0 -1.01"/>
    <geom type="box" size="0.05 0.08 0.05" pos="0 0 -0.6"/>
    <camera name="left" pos="0 0 0" fovy="{FOVY}"/>
    <camera name="right" pos="{CFG.baseline} 0 0" fovy="{FOVY}"/>
  </worldbody>
</mujoco>
"""


def _render_depths() -> tuple[np.ndarray, np.ndarray]:
    model = mujoco.MjModel.from_xml_string(BOX_WALL_XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, height=H, width=W) as renderer:
        renderer.enable_depth_rendering()
        depths = []
        for cam in ("left", "right"):
            renderer.update_scene(data, cam)
            depths.append(renderer.render().astype(np.float32))
    return depths[0], depths[1]


def test_rendered_holes_are_exactly_what_the_rendered_right_imager_cannot_see():
    left, right = _render_depths()
    sensed = stereo_depth(left, FOCAL, NOISELESS, np.random.default_rng(0))
    # Where does each left pixel's point land in the right camera, and is it the first
    # surface there? (Both cameras look along -z; the right one is B along +x.)
    v, u = np.mgrid[0:H, 0:W]
    u_right = np.round(u - FOCAL * CFG.baseline / left).astype(int)
    inside = (u_right >= 0) & (u_right < W)
    seen_first = np.zeros((H, W), dtype=bool)
    seen_first[inside] = right[v[inside], u_right[inside]] > left[inside] - 0.01
    rows = slice(150, 210)  # the box spans rows 134..226, its shadow the same rows
    wall = left[rows] > 0.9
    holes = (sensed[rows] == 0) & wall
    hidden = ~seen_first[rows] & wall
    assert (hidden.sum(axis=1) >= 17 + 10).all()  # the left band and the box's shadow
    # The same pixels, give or take the one at the shadow's boundary, which the right image
    # samples half on the box.
    assert ((holes != hidden).sum(axis=1) <= 1).all()


def test_the_scene_cameras_holes_never_become_points_at_the_camera():
    from pvp.sim.scene import build_scene
    from pvp.sim.sensors import SceneCamera

    scene = build_scene()
    with SceneCamera(scene, np.random.default_rng(0)) as cam:
        frame = cam.capture(rgb=False)
    holes = frame.depth == 0
    assert 0.02 < holes.mean() < 0.3
    points = depth_to_points(frame.depth, CameraIntrinsics(W, H, FOVY), frame.cam_to_world)
    finite = np.isfinite(points[:, 0])
    np.testing.assert_array_equal(finite, ~holes.reshape(-1))
    distance = np.linalg.norm(points[finite] - frame.cam_to_world[:3, 3], axis=1)
    assert distance.min() > 0.3  # the rack and table are 0.7 m and more from the camera
