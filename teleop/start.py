"""Teaching starts from PvP's own pick-up: a plate grasped in its slot, held up high.

The simulated teacher and the teach view start every demonstration where PvP collection and
policy evaluation start theirs (:func:`pvp.collection.start.pick_up`: the grasp planner's
grasp, compliant closing, tactile regrasps, retrieval to the fixed clearance pose plus noise),
so the sources differ only in how the placing motion is made. This module adds what teaching
needs on top: standing the chosen plate in the chosen slot first (the teach view's Reset), and
where the hand must go to put the plate back given how it sits in the hand now.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from pvp.collection.bundle import SimBundle
from pvp.collection.config import CollectionConfig
from pvp.dataset import DatasetMeta
from pvp.errors import ConfigError
from pvp.seeding import TeachingStreams
from pvp.sim.arrangement import RESTAND_SETTLE, shift_plates
from pvp.sim.scene import Scene
from pvp.sim.world import SimWorld
from pvp.tasks import DEFAULT_TASK
from pvp.timing import POLICY_RATE_HZ


def teaching_bundle(
    streams: TeachingStreams, task: str = DEFAULT_TASK, cfg: CollectionConfig | None = None
) -> SimBundle:
    """The scene, robot and sensors teaching picks its starts up with (make it on the thread
    that will render: its cameras hold EGL contexts). Use as a context manager.

    Args:
        streams: The teaching run's streams.
        task: The scene, with every other pick-up setting the default (when ``cfg`` is None).
        cfg: The pick-up's settings: scene variant, object schedule, rack arrangements.
    """
    return SimBundle(cfg if cfg is not None else CollectionConfig(task=task), streams.pick_up)


TEACH_RATE_HZ = POLICY_RATE_HZ  # the recorder's rate, stored with the data


def teaching_meta(teacher: str, cfg: CollectionConfig) -> DatasetMeta:
    """The metadata of a teaching run's file (``teach`` and the studies write the same): the
    teacher, the seed, the scene, and for the simulated teacher how its starts are chosen; a
    resume with other settings is refused.

    Args:
        teacher: ``"human"`` or ``"simulated"``.
        cfg: The pick-up's settings (:func:`teaching_bundle`).
    """
    config = {"task": cfg.task, "teacher": teacher, "seed": cfg.seed, "rate_hz": TEACH_RATE_HZ}
    config["scene"] = cfg.to_json_dict()["scene"]
    if teacher == "simulated":
        config.update(schedule=cfg.schedule, shuffle_every=cfg.shuffle_every)
    return DatasetMeta("kinesthetic", teacher, cfg.task, False, cfg.seed, config)


class HeldObject(Protocol):
    """An object in the hand and where it stood (a :class:`PickUp`, or a start's record)."""

    @property
    def object_name(self) -> str: ...

    @property
    def object_goal(self) -> np.ndarray: ...


def place_pose_now(start: HeldObject, tcp: np.ndarray, plate_pose: np.ndarray) -> np.ndarray:
    """The TCP pose that puts the plate back where it stood, given how it sits in the hand now.

    A person aims the plate, not the hand: if the plate has slipped in the fingers, the hand
    must end elsewhere than where it grasped.
    """
    in_hand = np.linalg.inv(tcp) @ plate_pose
    return start.object_goal @ np.linalg.inv(in_hand)


def slot_of(scene: Scene, plate: str) -> str:
    """The slot whose span holds the plate's centre (nearest slot if none)."""
    y = scene.object_pose(plate)[1, 3]
    return min(scene.slots, key=lambda s: abs(s.center[1] - y)).name


def stand_in_slot(world: SimWorld, plate: str, slot: str) -> None:
    """Stand ``plate`` in ``slot`` instead of its own (on a freshly reset scene).

    The slots are identical along the rack, so the plate's settled pose shifted by the slots'
    distance is a resting pose in the new slot; a short settle then lets the contacts take
    over, and the placement test confirms it stands there. A plate already standing in
    ``slot`` swaps places with it.

    Raises:
        ConfigError: No such slot, or the object is not a plate.
        TeachingError: The plate did not settle in the slot.
    """
    from teleop.errors import TeachingError

    scene = world.scene
    slots = {s.name: s for s in scene.slots}
    if slot not in slots:
        raise ConfigError(f"unknown slot {slot!r}: this rack has {', '.join(slots)}")
    if scene.object(plate).category != "plate":
        raise ConfigError(f"{plate} is not a plate; choose one of the plates")
    here = slot_of(scene, plate)
    if here == slot:
        return
    shift = slots[slot].center[1] - slots[here].center[1]
    moves = {plate: shift}
    for other, obj in scene.objects.items():
        if other != plate and obj.category == "plate" and slot_of(scene, other) == slot:
            moves[other] = -shift
    shift_plates(scene, moves)
    world.wait(RESTAND_SETTLE)
    placed = world.where(plate)
    if placed.target != slot:
        raise TeachingError(f"{plate} did not settle in {slot} ({placed.reason or placed.target})")
