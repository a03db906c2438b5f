"""Sensors: the wrist RGB camera, the scene RGB-D camera with segmentation, the finger pads.

Rendering is offscreen (EGL on a headless machine; the variable is set in ``pvp/__init__``).
An EGL context belongs to the thread that made it, so create and use cameras on the
simulation thread, and close them (or use them as context managers) when done.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pvp.errors import ArrayError
from pvp.se3 import make_pose, rotvec_to_matrix
from pvp.sim.depth_model import focal_length, stereo_depth
from pvp.sim.scene import Scene

SEG_BACKGROUND = -1


class _Camera:
    def __init__(self, scene: Scene, camera: str, width: int, height: int) -> None:
        self.scene = scene
        self.camera = camera
        self.camera_id = scene.model.camera(camera).id
        self.width, self.height = width, height
        self._renderer = mujoco.Renderer(scene.model, height=height, width=width)
        # Headless settings: no shadows, reflections or skybox (benchmarks/sim_speed.py).
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0

    @property
    def fovy_deg(self) -> float:
        """Vertical field of view, degrees."""
        return float(self.scene.model.cam_fovy[self.camera_id])

    def pose(self) -> np.ndarray:
        """True world pose of the camera (4x4; MuJoCo convention: looks along -z, +y up)."""
        d = self.scene.data
        return make_pose(d.cam_xpos[self.camera_id], d.cam_xmat[self.camera_id].reshape(3, 3))

    def rgb(self) -> np.ndarray:
        """An RGB image (H, W, 3) uint8 of the current state."""
        r = self._renderer
        r.update_scene(self.scene.data, self.camera)
        return r.render().copy()

    def segmentation(self) -> np.ndarray:
        """Object-index segmentation (H, W) int32: index into ``scene.objects``, -1 elsewhere."""
        r = self._renderer
        r.enable_segmentation_rendering()
        try:
            r.update_scene(self.scene.data, self.camera)
            raw = r.render()
        finally:
            r.disable_segmentation_rendering()
        ids, types = raw[..., 0], raw[..., 1]
        is_geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
        out = np.full(ids.shape, SEG_BACKGROUND, dtype=np.int32)
        out[is_geom] = self.scene.geom_object_index[ids[is_geom]]
        return out

    def close(self) -> None:
        """Free the rendering context."""
        self._renderer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class WristCamera(_Camera):
    """The policy's camera on the hand (128x128 by default)."""

    def __init__(self, scene: Scene, size: int | None = None) -> None:
        size = size or scene.config.wrist_size
        super().__init__(scene, "wrist", size, size)


class OverviewCamera(_Camera):
    """The fixed camera that shows the whole scene, for pictures and videos (no policy sees it)."""

    def __init__(self, scene: Scene, width: int = 320, height: int = 240) -> None:
        super().__init__(scene, "overview", width, height)


@dataclass(frozen=True)
class RGBDFrame:
    """One scene-camera capture, as the grasp planner sees it.

    Attributes:
        rgb: (H, W, 3) uint8, or (0, 0, 3) when the capture skipped colour.
        depth: (H, W) float32 metric depth along the optical axis as the camera's depth
            model senses it; 0 where it returns none (the stereo model's invalid pixels).
        segmentation: (H, W) int32 object index into ``object_names``, -1 for background.
        object_names: Names of the objects, indexed by segmentation ids.
        cam_to_world: The camera pose the planner *believes* (true pose + calibration error).
        fovy_deg: Vertical field of view.
    """

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    object_names: tuple[str, ...]
    cam_to_world: np.ndarray
    fovy_deg: float


class SceneCamera(_Camera):
    """The fixed RGB-D camera with instance segmentation, a depth model and calibration error.

    The calibration error is drawn once per camera (as a real calibration is done once), from
    the scene's :class:`~pvp.sim.config.CameraConfig`; the depth model's error is drawn per
    capture (``ideal``: none; ``pixel-noise``: independent per-pixel noise; ``stereo``:
    :func:`~pvp.sim.depth_model.stereo_depth`).

    Args:
        scene: The scene it looks at.
        calibration: Source of the calibration error.
        depth_noise: Source of the depth noise; the calibration's generator, after the
            calibration, when None.
    """

    def __init__(
        self,
        scene: Scene,
        calibration: np.random.Generator,
        depth_noise: np.random.Generator | None = None,
    ) -> None:
        cfg = scene.config.camera
        super().__init__(scene, "scene", cfg.width, cfg.height)
        self.config = cfg
        self.object_names = tuple(scene.objects)
        self.draw_errors(calibration, depth_noise)

    def draw_errors(
        self, calibration: np.random.Generator, depth_noise: np.random.Generator | None = None
    ) -> None:
        """Draw the calibration error and take the depth noise's source (the constructor's
        arguments), as a new camera would, keeping the renderer."""
        cfg = self.config
        dt = calibration.normal(0.0, cfg.extrinsic_translation_error, 3)
        dr = calibration.normal(0.0, np.deg2rad(cfg.extrinsic_rotation_error_deg), 3)
        self._depth_noise = calibration if depth_noise is None else depth_noise
        self.calibration_error = make_pose(dt, rotvec_to_matrix(dr))

    def believed_pose(self) -> np.ndarray:
        """The camera pose as calibrated: truth composed with the calibration error."""
        return self.pose() @ self.calibration_error

    def ideal_depth(self) -> np.ndarray:
        """The rendered depth of the current state (H, W) float32, metres, without error."""
        r = self._renderer
        r.enable_depth_rendering()
        try:
            r.update_scene(self.scene.data, self.camera)
            return r.render().astype(np.float32)
        finally:
            r.disable_depth_rendering()

    def sense(self, ideal: np.ndarray) -> np.ndarray:
        """The depth the camera's model returns for the rendered depth ``ideal``."""
        model = self.config.depth_model
        if model == "stereo":
            focal = focal_length(self.height, self.fovy_deg)
            return stereo_depth(ideal, focal, self.config.stereo, self._depth_noise)
        if model == "pixel-noise" and self.config.depth_noise > 0:
            noise = self._depth_noise.normal(0.0, self.config.depth_noise, ideal.shape)
            return ideal + noise.astype(np.float32)
        return ideal

    def capture(self, rgb: bool = True) -> RGBDFrame:
        """Render RGB, depth (as the depth model senses it) and segmentation.

        Args:
            rgb: Also render the colour image. The grasp planner reads only depth and the
                masks, so collection skips it (one render pass of three).
        """
        if rgb:
            r = self._renderer
            r.update_scene(self.scene.data, self.camera)
            colour = r.render().copy()
        else:
            colour = np.zeros((0, 0, 3), dtype=np.uint8)
        depth = self.sense(self.ideal_depth())
        segmentation = self.segmentation()
        return RGBDFrame(
            colour,
            depth,
            segmentation,
            self.object_names,
            self.believed_pose(),
            self.fovy_deg,
        )


@dataclass(frozen=True)
class TactileReading:
    """Both finger pads' taxel images.

    Attributes:
        left: (rows, cols) penetration depth per taxel, metres; row 0 at the fingertip.
        right: The same for the right pad.
        pitch: Taxel spacing along the pad, metres.
    """

    left: np.ndarray
    right: np.ndarray
    pitch: float


def compute_sensors(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Fill ``data.sensordata`` as the last forward pass would have, had it computed sensors.

    Scenes step with sensors off (``pvp.sim.scene``). A sensor reads the kinematics, contacts
    and velocities of the last forward pass, which a step leaves in place (it integrates only
    the state), so the values are those the step's own pass would have written.
    """
    flag = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    disabled = model.opt.disableflags
    model.opt.disableflags = disabled & ~flag
    try:
        mujoco.mj_sensorPos(model, data)
        mujoco.mj_sensorVel(model, data)
        mujoco.mj_sensorAcc(model, data)
    finally:
        model.opt.disableflags = disabled


class TactileSensor:
    """Reads MuJoCo's native tactile sensors on the two pads into images."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        hand = scene.hand
        self.rows, self.cols = hand.taxel_rows, hand.taxel_cols
        n = self.rows * self.cols
        m = scene.model
        self._adr = {}
        for side in ("left", "right"):
            sid = m.sensor(f"tactile_{side}").id
            if m.sensor_dim[sid] != 3 * n:
                raise ArrayError(
                    f"tactile_{side} reads {m.sensor_dim[sid]} values, the hand's taxel grid "
                    f"needs {3 * n}: build the scene with the same HandGeometry"
                )
            self._adr[side] = int(m.sensor_adr[sid])
        self.n = n

    def _image(self, side: str) -> np.ndarray:
        adr = self._adr[side]
        depth = self.scene.data.sensordata[adr : adr + self.n]  # the first block: depth
        # Taxels were laid out row-major, rows along TCP +z (toward the fingertip) and columns
        # along the pad's y, which is TCP -x: flip both so that row 0 is the fingertip and
        # columns run along TCP +x, as the tactile analysis expects.
        img = np.asarray(depth, dtype=float).reshape(self.rows, self.cols)[::-1, ::-1]
        return np.maximum(img, 0.0)

    def read(self) -> TactileReading:
        """The current taxel images of both pads."""
        compute_sensors(self.scene.model, self.scene.data)
        return TactileReading(
            self._image("left"), self._image("right"), self.scene.hand.taxel_pitch
        )
