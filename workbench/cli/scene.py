"""``pvp-workbench scene``: render the simulated world so a newcomer can see it at once."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from pvp.errors import OutputError
from pvp.seeding import check_seed
from pvp.tasks import DEFAULT_TASK, TASKS
from workbench.output import check_writable_dir, write_files
from workbench.scene_options import add_scene_arguments, scene_config
from workbench.scene_outputs import FILES, IMAGES

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``scene`` sub-command."""
    p = sub.add_parser(
        "scene",
        help="render the scene: overview, scene RGB-D, wrist camera, tactile images, objects",
        description=(
            "Build a scene, grasp one plate with a ground-truth rim grasp (dishrack), and write "
            "overview.png, scene_rgb.png, scene_depth.png (as the stereo camera senses it; "
            "black: no depth), scene_segmentation.png, scene_points.png (the point cloud of "
            "the ideal and the sensed depth, from above), wrist.png, tactile_left.png, "
            "tactile_right.png and objects.json into --out."
        ),
    )
    p.add_argument(
        "--task", choices=TASKS, default=DEFAULT_TASK, help=f"which scene (default {DEFAULT_TASK})"
    )
    p.add_argument("--out", type=Path, required=True, help="output folder (created if missing)")
    add_scene_arguments(p)
    p.add_argument(
        "--object",
        default=None,
        help="plate to grasp for the wrist and tactile images (default: the first plate)",
    )
    p.add_argument("--no-grasp", action="store_true", help="leave the arm at home")
    p.add_argument("--seed", type=int, default=0, help="seed of the camera's sensing errors")
    p.add_argument("--force", action="store_true", help="replace the files of an earlier run")
    p.set_defaults(func=run, kept=lambda args: f"nothing was written to {args.out}")


def run(args: argparse.Namespace) -> int:
    """Validate everything, render in memory, then write all files at once."""
    import cv2

    from pvp.render.overview import render_overview
    from pvp.sim.scene import build_scene

    check_seed(args.seed)
    config = scene_config(args, args.task)
    check_writable_dir(args.out, FILES, args.force)
    scene = build_scene(config)
    if args.object is not None:
        scene.object(args.object)  # unknown names fail here, before anything is written
    images, objects = render_overview(
        scene,
        grasp_object=args.object,
        grasp=not args.no_grasp,
        seed=args.seed,
    )
    files: dict[str, bytes] = {}
    for name in IMAGES:
        img = images[name]
        ok, buf = cv2.imencode(".png", img[..., ::-1] if img.ndim == 3 else img)
        if not ok:
            raise OutputError(f"could not encode {name} as PNG; check the OpenCV install")
        files[f"{name}.png"] = buf.tobytes()
    files["objects.json"] = (json.dumps(objects, indent=2) + "\n").encode()
    write_files(args.out, files)
    print(f"wrote {len(files)} files to {args.out}")
    return 0
