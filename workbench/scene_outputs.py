"""What ``pvp-workbench scene`` writes: one list for the command and the app's preview."""

from __future__ import annotations

IMAGES = (
    "overview",
    "scene_rgb",
    "scene_depth",
    "scene_segmentation",
    "scene_points",
    "wrist",
    "tactile_left",
    "tactile_right",
)
FILES = (*(f"{name}.png" for name in IMAGES), "objects.json")
