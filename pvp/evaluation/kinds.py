"""The kinds of evaluation start, and the scene each kind is drawn and rolled out in.

A ``"rack"`` start picks a plate up from its slot in the task's default scene, as every PvP
demo starts. A ``"table"`` start picks it up from the plate stand beside the rack, in the
scene where that plate starts on the stand and its own slot is free: the paper's
generalisation case, a plate picked up from the table. The start holds its scene, so the
rollout runs in the scene the start was drawn in.
"""

from __future__ import annotations

from typing import Literal

from pvp.errors import ConfigError
from pvp.sim.config import DishRackConfig, SceneConfig
from pvp.tasks import TASK_TABLE, task_named

StartKind = Literal["rack", "table"]
START_KINDS: tuple[str, ...] = ("rack", "table")
SCENE_CHOICES: tuple[str, ...] = ("data", "default")  # the data's scene, or the task's default
TABLE_HOME = "table"  # where a table start's plate came from: no target, so any free slot


def check_kind(task: str, kind: str) -> None:
    """Refuse a kind of start that does not exist, or that the task has no scene for.

    Raises:
        ConfigError: ``kind`` is not a start kind, or not one the task has (``"table"``
            outside the dish rack), or ``task`` is not a task.
    """
    if kind not in START_KINDS:
        raise ConfigError(f"unknown start {kind!r}: valid starts are {', '.join(START_KINDS)}")
    record = task_named(task)
    if kind not in record.start_kinds:  # only the dish rack has a plate stand
        having = " or ".join(t.name for t in TASK_TABLE.values() if kind in t.start_kinds)
        raise ConfigError(
            f"--start {kind} needs a {having} policy: the {task} task has no plate stand; "
            f"use --start {' or '.join(record.start_kinds)}"
        )


def start_scene(task: str, kind: str, object_name: str) -> SceneConfig:
    """The scene a start of ``kind`` that picks up ``object_name`` is drawn and rolled out in.

    Raises:
        ConfigError: As :func:`check_kind`, or the object is not a plate of the rack.
    """
    check_kind(task, kind)
    if kind == "rack":
        return SceneConfig(task=task)
    return SceneConfig(task=task, rack=DishRackConfig(table_plate=object_name))


def kind_of(scene: SceneConfig) -> StartKind:
    """The kind of start a scene is for: ``"table"`` when a plate starts on the stand."""
    return "rack" if scene.rack.table_plate is None else "table"
