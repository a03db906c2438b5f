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
from pvp.world import World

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


def _close(world: World, cfg: CollectionConfig) -> None:
    if cfg.ccg:
        world.set_stiffness(CLOSING)
    world.grip()
    if cfg.ccg:
        world.hold_here()  # where the contact constraints put the hand
    world.set_stiffness(ROTATION_COMPLIANT)


def _assess(world: World, cfg: CollectionConfig) -> GraspAssessment:
    reading = world.tactile()
    return assess_grasp(reading.left, reading.right, cfg.tactile, world.finger_opening())


def execute_grasp(world: World, plan: GraspPlan, cfg: CollectionConfig) -> GraspOutcome:
    """Run the grasping phase of one cycle and return how it ended."""
    width = pre_open_width(plan, cfg)
    world.set_stiffness(STIFF)
    world.set_gripper_width(width)
    grasp = nearest_symmetric(plan.grasp, world.tcp_pose())
    pregrasp = pregrasp_of(grasp, cfg.planner.sampler.pregrasp_offset)
    world.move_to(pregrasp, speed=cfg.approach_speed, settle=cfg.settle.pregrasp)
    world.move_to(grasp, speed=cfg.grasp_speed, settle=cfg.settle.contact)
    _close(world, cfg)
    regrasps = 0
    assessment = _assess(world, cfg)
    while (
        cfg.tr and assessment.status in ("partial", "no_contact") and (regrasps < cfg.max_regrasps)
    ):
        regrasps += 1
        target = world.tcp_pose() @ assessment.correction
        logger.info(
            "TR regrasp %d: %s, taxels %s", regrasps, assessment.status, assessment.active_taxels
        )
        world.set_gripper_width(width)
        world.wait(cfg.settle.regrasp_open)
        world.set_stiffness(STIFF)
        world.hold_here()
        world.move_to(target, speed=cfg.regrasp_speed, settle=cfg.settle.contact)
        _close(world, cfg)
        assessment = _assess(world, cfg)
    return GraspOutcome(
        world.tcp_pose(),
        regrasps,
        assessment.status,
        assessment.active_taxels,
        world.finger_opening(),
        trusted=not cfg.tr or assessment.full_contact,
    )


def let_go(world: World, plan: GraspPlan, cfg: CollectionConfig) -> None:
    """Open to the pre-grasp width and back out stiffly along the approach to the pregrasp."""
    world.set_gripper_width(pre_open_width(plan, cfg))
    world.wait(cfg.settle.let_go_open)
    world.set_stiffness(STIFF)
    world.hold_here()
    back = pregrasp_of(world.tcp_pose(), cfg.planner.sampler.pregrasp_offset)
    world.move_to(back, speed=cfg.grasp_speed, settle=cfg.settle.contact)
