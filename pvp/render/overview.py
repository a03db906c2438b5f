"""A first look at a scene: every camera's image and the tactile pads during a held grasp."""

from __future__ import annotations

import numpy as np

from pvp.render.images import depth_image, segmentation_image, tactile_image
from pvp.se3 import matrix_to_quat
from pvp.seeding import SeedTree
from pvp.sim.reference_grasps import hold_reference_grasp
from pvp.sim.robot import SimRobot
from pvp.sim.scene import Scene
from pvp.sim.sensors import OverviewCamera, SceneCamera, TactileSensor, WristCamera


def render_overview(
    scene: Scene, grasp_object: str | None = None, seed: int = 0, grasp: bool = True
) -> tuple[dict[str, np.ndarray], list[dict]]:
    """Render the scene's cameras and tactile pads.

    Args:
        scene: A freshly built scene.
        grasp_object: Plate to hold (dishrack only; default the first plate).
        seed: The seed whose collection streams (:mod:`pvp.seeding`) give the scene camera's
            calibration error and depth noise, as a collection run with that seed draws them.
        grasp: Whether to hold a plate (False: the arm stays at home).

    Returns:
        Images by name (RGB uint8) and the objects as JSON-ready dicts.
    """
    robot = SimRobot(scene)
    plates = [n for n, o in scene.objects.items() if o.category == "plate"]
    if grasp and scene.rack is not None and plates:
        hold_reference_grasp(robot, grasp_object or plates[0])
    images: dict[str, np.ndarray] = {}
    reading = TactileSensor(scene).read()
    images["tactile_left"] = tactile_image(reading.left)
    images["tactile_right"] = tactile_image(reading.right)
    with WristCamera(scene) as wrist:
        images["wrist"] = wrist.rgb()
    streams = SeedTree(seed).collection()
    with SceneCamera(scene, streams.calibration, streams.depth_noise) as cam:
        frame = cam.capture()
    images["scene_rgb"] = frame.rgb
    images["scene_depth"] = depth_image(frame.depth)
    images["scene_segmentation"] = segmentation_image(
        frame.segmentation, [scene.objects[n].rgba for n in frame.object_names]
    )
    with OverviewCamera(scene, 960, 720) as overview:
        images["overview"] = overview.rgb()
    return images, _object_list(scene)


def _object_list(scene: Scene) -> list[dict]:
    """Every object with its name, category, colour and pose, as JSON-ready dicts."""
    objects = []
    for name, obj in scene.objects.items():
        pose = scene.object_pose(name)
        objects.append(
            {
                "name": name,
                "category": obj.category,
                "colour": obj.colour,
                "rgba": list(obj.rgba),
                "position": pose[:3, 3].round(5).tolist(),
                "quaternion_wxyz": matrix_to_quat(pose[:3, :3]).round(6).tolist(),
            }
        )
    return objects
