"""The start of a placing demonstration: a plate already grasped, held at a clearance pose.

As PvP's retrieval does: grasp the plate in its slot (here with the ground-truth rim grasp),
move compliant in rotation to the pregrasp, then to a clearance pose = a fixed pose above the
rack + N(0, 2.5 cm) per axis. None of this is recorded; the demonstration places the
plate from there. The grasp pose doubles as the place pose: putting the hand back where it
grasped puts the plate back in its slot.

"Clear" means clear of the other plates, not only of the tines: a plate hangs about its own
diameter below the hand, and the plates standing in the rack reach higher than the tines. The
fixed pose is therefore as high as the tallest thing in the rack plus the held plate's hang
plus a margin, and the carry goes straight up out of the slot before it goes across.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pvp.collection.config import CLEARANCE_SIGMA
from pvp.errors import ConfigError
from pvp.placement import MIN_LIFT, placement_status, plate_bottom
from pvp.se3 import make_pose, pregrasp_of
from pvp.sim.config import PREGRASP_OFFSET
from pvp.sim.controller import MINIMAL, ROTATION_COMPLIANT, STIFF
from pvp.sim.reference_grasps import plate_rim_grasp
from pvp.sim.robot import SimRobot


@dataclass(frozen=True)
class StartConfig:
    """How the arm reaches a demonstration's start (metres, m/s, seconds).

    Attributes:
        clearance_sigma: Standard deviation of the clearance noise per axis.
        clearance_margin: Height by which the held plate's lowest point clears the tallest
            thing in the rack at the noise-free clearance pose: two noise sigmas, so that a
            draw 2 sigma low still clears it.
        pre_open: Per-finger opening before the approach (the neighbouring plates are close).
        open_wait: Time for the fingers to reach ``pre_open``.
        approach_speed: TCP speed to the pregrasp.
        grasp_speed: TCP speed from the pregrasp to the grasp.
        withdraw_speed: TCP speed back to the pregrasp with the plate, compliant in rotation.
        carry_speed: TCP speed up out of the rack and across to the clearance pose.
        settle: Rest at the pregrasp, at the grasp and back at the pregrasp.
        clearance_settle: Rest at the clearance pose before the grasp is checked.
        min_opening: Distance between the pads below which the fingers closed on nothing.
    """

    clearance_sigma: float = CLEARANCE_SIGMA
    clearance_margin: float = 2 * CLEARANCE_SIGMA
    pre_open: float = 0.015
    open_wait: float = 0.2
    approach_speed: float = 0.15
    grasp_speed: float = 0.08
    withdraw_speed: float = 0.1
    carry_speed: float = 0.06
    settle: float = 0.1
    clearance_settle: float = 0.4
    min_opening: float = 0.004


@dataclass(frozen=True)
class HeldStart:
    """Where a demonstration starts and where it should end.

    Attributes:
        plate: The held plate.
        slot: Name of the slot it came from (its place target).
        place_pose: TCP pose (4, 4) that puts the plate back in the slot (the grasp pose).
        clearance_pose: TCP target (4, 4) the arm was sent to (fixed pose + noise).
        plate_goal: The plate's pose (4, 4) standing in the slot before it was grasped.
    """

    plate: str
    slot: str
    place_pose: np.ndarray
    clearance_pose: np.ndarray
    plate_goal: np.ndarray

    def place_pose_now(self, tcp: np.ndarray, plate_pose: np.ndarray) -> np.ndarray:
        """The TCP pose that puts the plate at its goal, given how it sits in the hand now.

        A person aims the plate, not the hand: if the plate has slipped in the fingers, the
        hand must end elsewhere than where it grasped.
        """
        in_hand = np.linalg.inv(tcp) @ plate_pose
        return self.plate_goal @ np.linalg.inv(in_hand)


def rack_top(robot: SimRobot, plate: str) -> float:
    """Height of the highest point in the rack other than ``plate``: tines and plates' rims."""
    scene = robot.scene
    assert scene.rack is not None
    top = scene.rack.tine_top
    for spec in scene.config.rack.plates:
        if spec.name != plate:
            top = max(top, plate_top(scene, spec.name))
    return top


def plate_top(scene, name: str) -> float:
    """Height of a plate's highest rim point (the mirror of :func:`plate_bottom`)."""
    bottom = plate_bottom(scene, name)
    return float(2 * scene.object_pose(name)[2, 3] - bottom[2])


def fixed_clearance_pose(
    robot: SimRobot, orientation: np.ndarray, plate: str, hang: float, margin: float
) -> np.ndarray:
    """The noise-free clearance pose: above the rack's centre, hand as when grasping.

    Args:
        robot: The simulation (the other plates standing where they are now).
        orientation: Hand orientation (3, 3).
        plate: The held plate (left out of the obstacles).
        hang: How far the held plate's lowest point is below the TCP, metres.
        margin: Height by which the plate's lowest point clears the rack's top, metres.
    """
    cx, cy = robot.scene.config.rack.center
    height = rack_top(robot, plate) + hang + margin
    return make_pose(np.array([cx, cy, height]), orientation)


def slot_of(robot: SimRobot, plate: str) -> str:
    """The slot whose span holds the plate's centre (nearest slot if none)."""
    y = robot.scene.object_pose(plate)[1, 3]
    slots = robot.scene.slots
    return min(slots, key=lambda s: abs(s.center[1] - y)).name


def stand_in_slot(robot: SimRobot, plate: str, slot: str) -> None:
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

    scene = robot.scene
    slots = {s.name: s for s in scene.slots}
    if slot not in slots:
        raise ConfigError(f"unknown slot {slot!r}: this rack has {', '.join(slots)}")
    if scene.object(plate).category != "plate":
        raise ConfigError(f"{plate} is not a plate; choose one of the plates")
    here = slot_of(robot, plate)
    if here == slot:
        return
    shift = slots[slot].center[1] - slots[here].center[1]
    moves = {plate: shift}
    for other, obj in scene.objects.items():
        if other != plate and obj.category == "plate" and slot_of(robot, other) == slot:
            moves[other] = -shift
    m, d = scene.model, scene.data
    for name, dy in moves.items():
        joint = int(m.body(name).jntadr[0])
        qadr, vadr = int(m.jnt_qposadr[joint]), int(m.jnt_dofadr[joint])
        d.qpos[qadr + 1] += dy
        d.qvel[vadr : vadr + 6] = 0.0
    mujoco.mj_forward(m, d)
    robot.wait(0.5)
    placed = placement_status(scene, plate)
    if placed.target != slot:
        raise TeachingError(f"{plate} did not settle in {slot} ({placed.reason or placed.target})")


def _grasp_in_slot(robot: SimRobot, grasp: np.ndarray, cfg: StartConfig) -> None:
    """Pre-open, approach, close compliantly (CCG) and withdraw to the pregrasp."""
    pregrasp = pregrasp_of(grasp, PREGRASP_OFFSET)
    robot.set_stiffness(STIFF)
    robot.gripper_target = cfg.pre_open
    robot.wait(cfg.open_wait)
    robot.move_to(pregrasp, speed=cfg.approach_speed, settle=cfg.settle)
    robot.move_to(grasp, speed=cfg.grasp_speed, settle=cfg.settle)
    robot.set_stiffness(MINIMAL)  # CCG: compliant while the fingers close
    robot.actuate_gripper(True)
    robot.set_stiffness(ROTATION_COMPLIANT)
    robot.hold_current_pose()
    robot.move_to(pregrasp, speed=cfg.withdraw_speed, settle=cfg.settle)


def _carry_to(robot: SimRobot, grasp: np.ndarray, clearance: np.ndarray, cfg: StartConfig) -> None:
    """Stiffly up out of the rack first, then across at the clearance height."""
    # Clear of the tines now: stiff again, so the carry does not swing the plate in the hand.
    robot.set_stiffness(STIFF)
    robot.hold_current_pose()
    up = pregrasp_of(grasp, PREGRASP_OFFSET)
    up[2, 3] = max(up[2, 3], clearance[2, 3])
    robot.move_to(up, speed=cfg.carry_speed, settle=0.0)
    robot.move_to(clearance, speed=cfg.carry_speed, settle=cfg.clearance_settle)


def grasp_to_clearance(
    robot: SimRobot,
    plate: str,
    rng: np.random.Generator,
    cfg: StartConfig | None = None,
) -> HeldStart:
    """Grasp ``plate`` in its slot and carry it to a sampled clearance pose.

    Args:
        robot: A robot whose scene has just been reset (the plate stands in a slot).
        plate: Plate name.
        rng: Source of the clearance noise.
        cfg: Speeds, rests and the clearance noise; the defaults when None.

    Returns:
        The start. The arm ends stiff, holding the clearance pose.

    Raises:
        ConfigError: The scene has no rack or the object is not a plate.
        TeachingError: The plate did not come up with the hand.
    """
    from teleop.errors import TeachingError

    cfg = cfg or StartConfig()
    scene = robot.scene
    if scene.rack is None or scene.object(plate).category != "plate":
        raise ConfigError(f"{plate} is not a plate in a dish rack; choose one of the plates")
    slot = slot_of(robot, plate)
    goal = scene.object_pose(plate)
    grasp = plate_rim_grasp(scene, plate)
    hang = float(grasp[2, 3] - plate_bottom(scene, plate)[2])
    _grasp_in_slot(robot, grasp, cfg)
    clearance = fixed_clearance_pose(robot, grasp[:3, :3], plate, hang, cfg.clearance_margin)
    clearance[:3, 3] += rng.normal(0.0, cfg.clearance_sigma, 3)
    _carry_to(robot, grasp, clearance, cfg)
    lifted = scene.object_pose(plate)[2, 3] - goal[2, 3]
    if lifted < MIN_LIFT or scene.finger_opening() < cfg.min_opening:
        raise TeachingError(f"{plate} slipped out of the hand on the way to the clearance pose")
    return HeldStart(plate, slot, grasp, clearance, goal)
