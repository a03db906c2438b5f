"""The workbench's tasks, one record each: everything that differs from one task to another.

Code that behaves differently per task reads the task's record (:func:`task_named`) and asks
it what the task has (a rack, a fixed setting of objects, the kinds of start), never compares
the task's name. A task is added by adding its record to :data:`TASK_TABLE`.
"""

from __future__ import annotations

from dataclasses import dataclass

from pvp.errors import ConfigError


@dataclass(frozen=True)
class SettingObject:
    """One object of a task's fixed setting (the table task's bowl, cup, plate and coaster).

    Attributes:
        name: The object's name in the scene.
        category: The noun a query matches (``"bowl"``, ``"plate"``...).
        colour: The colour word a query matches.
        movable: Whether the object is free to move (False: fixed to the table).
        target: The object it is placed on, or None for one that is not placed.
    """

    name: str
    category: str
    colour: str
    movable: bool
    target: str | None = None


@dataclass(frozen=True)
class Task:
    """What one task is made of, for every part that differs by task.

    Attributes:
        name: The task's name on the command line and in a dataset's attributes.
        env_id: Its Gymnasium id (``pvp.envs``).
        default_query: The objects a collection names when no query is given.
        clearance_offset: The fixed clearance pose, in metres from the scene's anchor (the
            rack's centre on its rails, or the middle of the setting's targets).
        has_rack: The scene is a dish rack with slots and a plate stand: the rack's options,
            re-standing the plates and table starts exist only there.
        start_kinds: The kinds of evaluation start (``pvp.evaluation.kinds``) it has.
        setting: The fixed objects of the scene, in build order (empty for the rack, whose
            plates come from its config).
        correctable: A simulated corrector knows how to finish its placing motion.
        teachable: The teach view can record it.
    """

    name: str
    env_id: str
    default_query: str
    clearance_offset: tuple[float, float, float]
    has_rack: bool
    start_kinds: tuple[str, ...]
    setting: tuple[SettingObject, ...] = ()
    correctable: bool = False
    teachable: bool = False

    @property
    def targets(self) -> dict[str, str]:
        """Each placed object of the setting and the object it is placed on."""
        return {o.name: o.target for o in self.setting if o.target is not None}


DISHRACK = Task(
    name="dishrack",
    env_id="pvp/PlaceDish-v0",
    default_query="plates",
    # Above the rack's centre (anchored on the rails) high enough that the largest plate, held
    # by its rim, clears the rims of the plates standing in the rack by 3 sigma of clearance
    # noise.
    clearance_offset=(-0.08, 0.0, 0.54),
    has_rack=True,
    start_kinds=("rack", "table"),
    correctable=True,
    teachable=True,
)
TABLE = Task(
    name="table",
    env_id="pvp/SetTable-v0",
    default_query="objects",
    # Above the table setting at the height of its per-object clearance poses.
    clearance_offset=(-0.08, 0.0, 0.45),
    has_rack=False,
    start_kinds=("rack",),
    setting=(
        SettingObject("bowl", "bowl", "orange", movable=True, target="dinner_plate"),
        SettingObject("cup", "cup", "blue", movable=True, target="coaster"),
        SettingObject("dinner_plate", "plate", "white", movable=False),
        SettingObject("coaster", "coaster", "brown", movable=False),
    ),
)
TASK_TABLE: dict[str, Task] = {t.name: t for t in (DISHRACK, TABLE)}
TASKS: tuple[str, ...] = tuple(TASK_TABLE)
TEACHABLE_TASKS: tuple[str, ...] = tuple(t.name for t in TASK_TABLE.values() if t.teachable)
DEFAULT_TASK = DISHRACK.name


def task_named(name: str) -> Task:
    """The record of the task called ``name``.

    Raises:
        ConfigError: No task has that name (the message lists the valid ones).
    """
    task = TASK_TABLE.get(name) if isinstance(name, str) else None
    if task is None:
        raise ConfigError(f"unknown task {name!r}: valid tasks are {', '.join(TASKS)}")
    return task
