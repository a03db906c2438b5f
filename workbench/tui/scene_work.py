"""The Scene tab's work: build a scene variant, list its objects, render its preview files."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

from pvp.sim.config import SceneConfig
from pvp.tasks import task_named
from workbench.output import check_writable_dir, write_files

PREVIEW_IMAGE = "overview.png"


@dataclass(frozen=True)
class SceneObjectRow:
    """One object as the Scene tab lists it.

    Attributes:
        name: Object name.
        category: "plate", "bowl", ...
        colour: Colour word a query can match.
        rgba: Render colour.
        movable: Whether collection and evaluation pick it up.
    """

    name: str
    category: str
    colour: str
    rgba: tuple[float, float, float, float]
    movable: bool


@dataclass(frozen=True)
class PreviewSettings:
    """What the Scene tab renders.

    Attributes:
        task: "dishrack" or "table".
        slots: Rack slots (None: the default rack; ignored by the table).
        plate: Plate held for the wrist and tactile images (None: the first plate).
        grasp: Hold a plate (False: the arm stays at home).
        seed: Seed of the scene camera's sensing errors.
        out: Folder the images and objects.json go to.
    """

    task: str
    slots: int | None
    plate: str | None
    grasp: bool
    seed: int
    out: Path


def scene_config(task: str, slots: int | None) -> SceneConfig:
    """The scene ``pvp-workbench scene --task TASK --slots N`` builds (same rule for the plates)."""
    from workbench.scene_options import scene_config as from_options

    slots = slots if task_named(task).has_rack else None
    return from_options(argparse.Namespace(slots=slots, pitch=None, plate=None), task)


def list_objects(task: str, slots: int | None) -> tuple[SceneObjectRow, ...]:
    """Build the scene variant and list its objects in build order."""
    from pvp.sim.scene import build_scene

    scene = build_scene(scene_config(task, slots))
    return tuple(
        SceneObjectRow(name, o.category, o.colour, tuple(o.rgba), bool(o.movable))
        for name, o in scene.objects.items()
    )


def render_preview(settings: PreviewSettings) -> Path:
    """Render every camera and the tactile pads and write them, with objects.json, at once.

    Builds its own scene, robot and cameras on the calling thread (EGL contexts belong to the
    thread that made them). Checks the folder and the plate before anything is written.

    Returns:
        The overview image's path.
    """
    import cv2

    from pvp.render.overview import render_overview
    from pvp.sim.scene import build_scene

    config = scene_config(settings.task, settings.slots)
    check_writable_dir(settings.out, option="Out")  # checked by the form; the disk may change
    scene = build_scene(config)
    if settings.plate is not None:
        scene.object(settings.plate)  # an unknown name fails here, before anything is written
    images, objects = render_overview(
        scene, grasp_object=settings.plate, grasp=settings.grasp, seed=settings.seed
    )
    files: dict[str, bytes] = {}
    for name, image in images.items():
        ok, buf = cv2.imencode(".png", image[..., ::-1] if image.ndim == 3 else image)
        if not ok:
            raise RuntimeError(f"could not encode {name}")
        files[f"{name}.png"] = buf.tobytes()
    files["objects.json"] = (json.dumps(objects, indent=2) + "\n").encode()
    write_files(settings.out, files)
    return settings.out / PREVIEW_IMAGE
