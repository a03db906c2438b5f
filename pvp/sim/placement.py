"""The placement test of :mod:`pvp.placement` measured on the simulated scene.

Geometry alone says which target an object is in (:func:`placement_status`); the judgement adds
that the fingers let go and the object rests (:func:`placement_now`); the full test opens the
hand, backs it away and waits first (:func:`check_placement`).
"""

from __future__ import annotations

import numpy as np

from pvp.outcomes import FailureMode
from pvp.placement import (
    MAX_REST_SPEED,
    ON_TOP_MAX_GAP,
    PLATE_MAX_RIM_LIFT,
    PLATE_MAX_TILT_DEG,
    TOUCH_GAP,
    UPRIGHT_MAX_TILT_DEG,
    PlacementResult,
)
from pvp.se3 import pregrasp_of
from pvp.sim.contact import bodies_within, body_velocity
from pvp.sim.panda import FINGER_OPEN_TARGET
from pvp.sim.robot import SimRobot
from pvp.sim.scene import Scene
from pvp.tasks import task_named


def touches_fingers(scene: Scene, name: str) -> bool:
    """Whether any finger geom is in contact with the object."""
    m, d = scene.model, scene.data
    if d.ncon == 0:
        return False
    fingers = (m.body("left_finger").id, m.body("right_finger").id)
    index = list(scene.objects).index(name)
    g1, g2 = d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon]
    on_finger1 = np.isin(m.geom_bodyid[g1], fingers)
    on_finger2 = np.isin(m.geom_bodyid[g2], fingers)
    on_object1 = scene.geom_object_index[g1] == index
    on_object2 = scene.geom_object_index[g2] == index
    return bool(np.any((on_finger1 & on_object2) | (on_finger2 & on_object1)))


def plate_bottom(scene: Scene, name: str) -> np.ndarray:
    """World position (3,) of a plate's lowest rim point: where it stands in a slot.

    A plate can lean either way against the tines, which moves its centre by a couple of
    centimetres; the lowest point is what the slot actually constrains.
    """
    pose = scene.object_pose(name)
    normal = pose[:3, 2]
    down = np.array([0.0, 0.0, -1.0]) - np.dot([0.0, 0.0, -1.0], normal) * normal
    down /= np.linalg.norm(down)
    radius = next(p.diameter for p in scene.config.rack.plates if p.name == name) / 2
    return pose[:3, 3] + down * radius


def plate_tilt_deg(scene: Scene, name: str) -> float:
    """How far a plate leans from upright in the rack's plane, degrees."""
    normal = scene.object_pose(name)[:3, 2]
    return float(np.degrees(np.arccos(min(1.0, abs(float(normal[1]))))))


def slot_between_tines(scene: Scene, name: str) -> str | None:
    """The slot whose gap holds a plate's lowest point, below the tine tops and over the
    rack (it may still be above the rails); None when it is not down in any slot."""
    bottom = plate_bottom(scene, name)
    rack = scene.rack
    if abs(bottom[0] - scene.config.rack.center[0]) > rack.rail_offset:
        return None
    if bottom[2] > rack.tine_top:
        return None
    for slot in scene.slots:
        if abs(bottom[1] - slot.center[1]) < slot.half_width:
            return slot.name
    return None


def _plate_in_slot(scene: Scene, name: str) -> PlacementResult:
    tilt = plate_tilt_deg(scene, name)
    if tilt > PLATE_MAX_TILT_DEG:
        return PlacementResult(
            False, None, f"plate tilted {tilt:.0f} deg from upright", FailureMode.WRONG_ANGLE
        )
    bottom = plate_bottom(scene, name)
    rack = scene.rack
    if abs(bottom[0] - scene.config.rack.center[0]) > rack.rail_offset:
        return PlacementResult(False, None, "plate is not over the rack", FailureMode.MISPLACED)
    if bottom[2] > rack.rail_height + PLATE_MAX_RIM_LIFT:
        return PlacementResult(
            False, None, "plate is not resting on the rails", FailureMode.NOT_RESTING
        )
    for slot in scene.slots:
        if abs(bottom[1] - slot.center[1]) < slot.half_width:
            return PlacementResult(True, slot.name)
    return PlacementResult(False, None, "plate is outside every slot", FailureMode.MISPLACED)


def bodies_touch(scene: Scene, a: str, b: str, within: float = TOUCH_GAP) -> bool:
    """Whether a colliding geom of body ``a`` lies within ``within`` (m) of one of body ``b``.

    Measured between the geoms, not read from the contacts: two bodies at rest against each
    other sleep, and a sleeping body has no contacts.
    """
    return bodies_within(scene, a, b, within)


def _on_top(scene: Scene, name: str, support: str) -> PlacementResult:
    pose = scene.object_pose(name)
    tilt = np.degrees(np.arccos(np.clip(pose[2, 2], -1.0, 1.0)))
    if tilt > UPRIGHT_MAX_TILT_DEG:
        return PlacementResult(
            False, None, f"{name} tilted {tilt:.0f} deg", FailureMode.WRONG_ANGLE
        )
    m, d = scene.model, scene.data
    base = m.body(support).id
    sup_xy = d.xpos[base][:2]
    # Over the support: the object's centre of mass lies above the support's top face (its
    # radius, the largest geom extent), so the support carries it, and the two touch.
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == base]
    sup_radius = max(float(m.geom_size[g][0]) for g in geoms)
    com_xy = d.xipos[m.body(name).id][:2]
    if np.linalg.norm(com_xy - sup_xy) > sup_radius or not bodies_touch(scene, name, support):
        return PlacementResult(
            False, None, f"{name} is not over the {support}", FailureMode.MISPLACED
        )
    sup_top = max(float(scene.data.geom_xpos[g][2] + scene.model.geom_size[g][1]) for g in geoms)
    if pose[2, 3] - sup_top > ON_TOP_MAX_GAP:
        return PlacementResult(
            False, None, f"{name} is not resting on the {support}", FailureMode.NOT_RESTING
        )
    return PlacementResult(True, support)


def placement_status(scene: Scene, name: str) -> PlacementResult:
    """Instantaneous geometric test: is the object inside a valid target right now?"""
    obj = scene.object(name)
    task = task_named(scene.config.task)
    if task.has_rack:
        if obj.category != "plate":
            return PlacementResult(
                False, None, f"{name} has no target in the rack", FailureMode.MISPLACED
            )
        return _plate_in_slot(scene, name)
    support = task.targets.get(name)
    if support is None:
        return PlacementResult(
            False, None, f"{name} has no target in the {task.name} task", FailureMode.MISPLACED
        )
    return _on_top(scene, name, support)


def check_placement(
    robot: SimRobot, name: str, stable_time: float = 1.0, retreat: float = 0.08
) -> PlacementResult:
    """The full test: released, the hand withdrawn, then resting in a valid target.

    The gripper is opened (it should already be), the hand backs off ``retreat`` metres along
    its approach axis (an object leaning on an open finger is not placed until the hand has
    left), and time runs for ``stable_time`` seconds before the object is judged.
    """
    scene = robot.scene
    robot.gripper_target = FINGER_OPEN_TARGET
    robot.wait(0.2)
    if retreat > 0:
        away = pregrasp_of(scene.tcp_pose(), retreat)
        robot.hold_current_pose()
        robot.move_to(away, speed=0.15, settle=0.0)
    robot.wait(stable_time)
    return placement_now(scene, name)


def placement_now(scene: Scene, name: str) -> PlacementResult:
    """The judgement of :func:`check_placement` on the scene as it is, moving nothing.

    The object is placed when no finger touches it, it moves slower than
    :data:`MAX_REST_SPEED`, and :func:`placement_status` finds it in a valid target. Neither
    the arm nor time moves, so it can judge a demonstration where its recording stopped.
    """
    if touches_fingers(scene, name):
        return PlacementResult(
            False, None, "the fingers still hold the object", FailureMode.NOT_RESTING
        )
    speed = float(np.linalg.norm(body_velocity(scene, name)[3:]))
    if speed > MAX_REST_SPEED:
        return PlacementResult(
            False, None, f"{name} still moving at {speed:.2f} m/s", FailureMode.NOT_RESTING
        )
    return placement_status(scene, name)
