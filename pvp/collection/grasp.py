"""The grasping phase: to pregrasp, to grasp, close (CCG: compliant first), TR regrasps.

CCG makes the arm compliant across the pads and in rotation before the fingers close, so the
contact constraints (the rack's tines, the plate's lean) pull the hand instead of the hand
pushing the plate; the new resting pose then becomes the target. Along the approach the arm
stays stiff: compliant there, the squeeze on a plate's round rim pushed the hand out until
the pads sat on the rim's edge. Without CCG the arm stays stiff at the commanded
grasp, and the plate is squeezed against the rack (a preload released during retrieval).

TR reads both pads after closing; on partial contact it opens to the pre-grasp width, moves by
the correction the tactile analysis computes (``T_tcp @ correction``) and closes again, at most
``max_regrasps`` times. A grasp TR still does not trust after that (partial contact, or the
fingers closed on nothing) is not carried away: the hand lets go and the cycle plans anew.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from pvp.grasping.antipodal import GraspPlan
from pvp.grasping.tactile import GraspAssessment, assess_grasp
from pvp.se3 import pregrasp_of
from pvp.sim.controller import CLOSING, ROTATION_COMPLIANT, STIFF
from pvp.sim.panda import FINGER_TRAVEL
from pvp.sim.reference_grasps import nearest_symmetric
from pvp.sim.robot import SimRobot
from pvp.sim.sensors import TactileSensor

from .config import CollectionConfig

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class GraspOutcome:
    """How the grasping phase ended.

    Attributes:
        grasp_pose: (4, 4) TCP pose when the hand closed for the last time.
        regrasps: TR regrasps made.
        status: The last tactile assessment's status ("full", "partial", ...).
        active_taxels: (left, right) active taxels at the end.
        opening: Finger opening at the end (m).
        trusted: False when TR is on and still reads something other than full contact: the
            object must not be retrieved with this grasp. Always True without TR, which has
            no way to tell.
    """

    grasp_pose: np.ndarray
    regrasps: int
    status: str
    active_taxels: tuple[int, int]
    opening: float
    trusted: bool = True


def pre_open_width(plan: GraspPlan, cfg: CollectionConfig) -> float:
    """Per-finger opening before closing: half the planned contact width plus clearance.

    Plates in neighbouring slots are a few centimetres apart, so the hand opens only as far as
    the planner's ``"fit"`` opening (contact width + ``width_clearance``), the opening its
    collision check cleared.
    """
    clearance = cfg.planner.sampler.width_clearance
    return float(min(FINGER_TRAVEL, (plan.width + clearance) / 2))


def _close(robot: SimRobot, cfg: CollectionConfig) -> None:
    if cfg.ccg:
        robot.set_stiffness(CLOSING)
    robot.actuate_gripper(True)
    if cfg.ccg:
        robot.hold_current_pose()  # where the contact constraints put the hand
    robot.set_stiffness(ROTATION_COMPLIANT)


def _assess(robot: SimRobot, sensor: TactileSensor, cfg: CollectionConfig) -> GraspAssessment:
    reading = sensor.read()
    return assess_grasp(reading.left, reading.right, cfg.tactile, robot.scene.finger_opening())


def execute_grasp(
    robot: SimRobot, plan: GraspPlan, cfg: CollectionConfig, sensor: TactileSensor
) -> GraspOutcome:
    """Run the grasping phase of one cycle and return how it ended."""
    width = pre_open_width(plan, cfg)
    robot.set_stiffness(STIFF)
    robot.gripper_target = width
    grasp = nearest_symmetric(plan.grasp, robot.scene.tcp_pose())
    pregrasp = pregrasp_of(grasp, cfg.planner.sampler.pregrasp_offset)
    robot.move_to(pregrasp, speed=cfg.approach_speed, settle=cfg.settle.pregrasp)
    robot.move_to(grasp, speed=cfg.grasp_speed, settle=cfg.settle.contact)
    _close(robot, cfg)
    regrasps = 0
    assessment = _assess(robot, sensor, cfg)
    while (
        cfg.tr and assessment.status in ("partial", "no_contact") and (regrasps < cfg.max_regrasps)
    ):
        regrasps += 1
        target = robot.scene.tcp_pose() @ assessment.correction
        logger.info(
            "TR regrasp %d: %s, taxels %s", regrasps, assessment.status, assessment.active_taxels
        )
        robot.gripper_target = width
        robot.wait(cfg.settle.regrasp_open)
        robot.set_stiffness(STIFF)
        robot.hold_current_pose()
        robot.move_to(target, speed=cfg.regrasp_speed, settle=cfg.settle.contact)
        _close(robot, cfg)
        assessment = _assess(robot, sensor, cfg)
    return GraspOutcome(
        robot.scene.tcp_pose(),
        regrasps,
        assessment.status,
        assessment.active_taxels,
        robot.scene.finger_opening(),
        trusted=not cfg.tr or assessment.full_contact,
    )


def let_go(robot: SimRobot, plan: GraspPlan, cfg: CollectionConfig) -> None:
    """Open to the pre-grasp width and back out stiffly along the approach to the pregrasp."""
    robot.gripper_target = pre_open_width(plan, cfg)
    robot.wait(cfg.settle.let_go_open)
    robot.set_stiffness(STIFF)
    robot.hold_current_pose()
    back = pregrasp_of(robot.scene.tcp_pose(), cfg.planner.sampler.pregrasp_offset)
    robot.move_to(back, speed=cfg.grasp_speed, settle=cfg.settle.contact)
