"""The start of every placing episode: an object picked up where it belongs, held up high.

PvP collection, policy evaluation, the simulated teacher and the teach view all start here,
so demonstrations of either source and the rollouts that judge policies share one start
distribution. The grasp planner plans on the scene camera's view; the hand grasps (compliant
closing and tactile regrasps as the ablation says); retrieval, compliant in rotation, backs
the object out along the approach to the pregrasp, lifts it straight up to the clearance
height (clear of everything standing in the rack) and carries it across to the clearance pose:
one fixed pose above the scene, the same for every object, plus N(0, sigma) per axis, in the
grasp's orientation. The retrieval is logged at 120 Hz; PvP reverses it into the place demo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvp.grasping.antipodal import GraspPlan, NoGraspError
from pvp.grasping.planner import plan_grasp
from pvp.grasping.query import select_objects
from pvp.placement import MIN_LIFT
from pvp.se3 import pregrasp_of
from pvp.sim.controller import ROTATION_COMPLIANT, STIFF
from pvp.sim.scene import Scene
from pvp.tasks import task_named
from pvp.world import World

from .config import CollectionConfig
from .grasp import GraspOutcome, execute_grasp, let_go


def clearance_anchor(scene: Scene) -> np.ndarray:
    """The scene point the fixed clearance pose is set from (3,): the rack's centre on the
    rails, or the middle of the table setting's targets on the table."""
    if scene.rack is not None:
        cx, cy = scene.config.rack.center
        return np.array([cx, cy, scene.rack.rail_height])
    supports = task_named(scene.config.task).targets.values()
    targets = [scene.object_pose(t)[:3, 3] for t in supports]
    return np.mean(targets, axis=0)


def fixed_clearance_position(scene: Scene, cfg: CollectionConfig) -> np.ndarray:
    """The noise-free clearance position (3,), the same for every object of the scene."""
    return clearance_anchor(scene) + np.asarray(cfg.clearance_offset, dtype=float)


def sample_clearance(
    grasp_pose: np.ndarray, fixed: np.ndarray, rng: np.random.Generator, sigma: float
) -> np.ndarray:
    """The clearance pose (4, 4): ``fixed + N(0, sigma)`` per axis, in the grasp's orientation."""
    pose = np.array(grasp_pose, dtype=float, copy=True)
    pose[:3, 3] = np.asarray(fixed, dtype=float) + rng.normal(0.0, sigma, 3)
    return pose


@dataclass(frozen=True)
class PoseLog:
    """The TCP poses logged during a retrieval, the grasp (T_0) first, the clearance (T_M) last.

    Attributes:
        times: (M+1,) sim-time stamps, seconds.
        poses: (M+1, 4, 4) TCP poses.
    """

    times: np.ndarray
    poses: np.ndarray

    @property
    def seconds(self) -> float:
        """How long the retrieval took in sim time."""
        return float(self.times[-1] - self.times[0])

    @property
    def samples(self) -> int:
        """Number of logged poses, M+1."""
        return len(self.times)


def retrieve(world: World, clearance: np.ndarray, cfg: CollectionConfig) -> PoseLog:
    """Carry the grasped object to ``clearance``: back to the pregrasp, up, across; returns the
    pose log."""
    world.set_stiffness(ROTATION_COMPLIANT)
    tcp_log = world.log_tcp(cfg.pose_log_hz)
    pre = pregrasp_of(world.tcp_pose(), cfg.planner.sampler.pregrasp_offset)
    world.move_to(pre, speed=cfg.retrieve_speed, settle=0.0)
    up = clearance.copy()
    up[:2, 3] = pre[:2, 3]
    up[2, 3] = max(clearance[2, 3], pre[2, 3])
    world.move_to(up, speed=cfg.retrieve_speed, settle=0.0)
    world.move_to(clearance, speed=cfg.retrieve_speed, settle=cfg.settle.clearance)
    return PoseLog(*tcp_log.stop())


@dataclass(frozen=True)
class PickUp:
    """An object held at a clearance pose.

    Attributes:
        object_name: The object.
        home: The target it stood in before the grasp (``slot_3``, ``coaster``; "" if none).
        plan: The planned grasp.
        grasp: How the grasping phase ended.
        clearance: The commanded clearance pose (4, 4): the controller's target now.
        object_goal: The object's pose (4, 4) where it stood before the grasp.
        retrieval: The retrieval's pose log.
    """

    object_name: str
    home: str
    plan: GraspPlan
    grasp: GraspOutcome
    clearance: np.ndarray
    object_goal: np.ndarray
    retrieval: PoseLog


@dataclass(frozen=True)
class Unretrieved:
    """A pick-up that did not end with the object held.

    Attributes:
        object_name: The object planned on; when no grasp was found, the one object the
            query names ("" when it names several).
        reason: What went wrong.
        plan: The plan, when there was one.
        grasp: The grasping phase's outcome, when it ran.
    """

    object_name: str
    reason: str
    plan: GraspPlan | None = None
    grasp: GraspOutcome | None = None


def to_scan_pose(world: World, scan_pose: np.ndarray, cfg: CollectionConfig) -> None:
    """Back away along the approach and return to ``scan_pose``, the TCP pose (4, 4) the
    scene camera plans from."""
    world.set_stiffness(STIFF)
    tcp = world.tcp_pose()
    if np.linalg.norm(tcp[:3, 3] - scan_pose[:3, 3]) > cfg.scan_tolerance:
        back = pregrasp_of(tcp, cfg.scan_backoff)
        world.move_to(back, speed=cfg.approach_speed, settle=0.0)
        world.move_to(scan_pose, speed=cfg.approach_speed, settle=cfg.settle.scan)


def pick_up(bundle, query: str, rng: np.random.Generator) -> PickUp | Unretrieved:
    """Plan, grasp and retrieve an object the query names, from the scan pose.

    Args:
        bundle: A :class:`~pvp.collection.bundle.SimBundle`: its world moves, its scene camera
            and scene say what there is to plan on.
        query: Text naming the objects to choose from ("plates", "green_plate").
        rng: Source of the planner's choices and the clearance noise.
    """
    cfg, world, scene = bundle.cfg, bundle.world, bundle.scene
    to_scan_pose(world, bundle.scan_pose, cfg)
    frame = bundle.camera.capture(rgb=False)  # the planner reads depth and masks only
    try:
        plan = plan_grasp(frame, list(scene.objects.values()), query, rng, cfg.planner)
    except NoGraspError as exc:
        return Unretrieved(_only_object(query, scene), f"no grasp: {exc}")
    name = plan.object_name
    home = world.where(name).target or ""
    goal = scene.object_pose(name)
    grasp = execute_grasp(world, plan, cfg)
    if not grasp.trusted:
        let_go(world, plan, cfg)
        why = f"TR gave up after {grasp.regrasps} regrasps ({grasp.status} contact)"
        return Unretrieved(name, why, plan, grasp)
    fixed = fixed_clearance_position(scene, cfg)
    clearance = sample_clearance(grasp.grasp_pose, fixed, rng, cfg.clearance_sigma)
    start_height = scene.object_pose(name)[2, 3]
    log = retrieve(world, clearance, cfg)
    lifted = scene.object_pose(name)[2, 3] - start_height
    if lifted < MIN_LIFT or not world.holds(name):
        world.set_gripper(False)
        world.wait(cfg.settle.drop)
        return Unretrieved(name, f"{name} not lifted ({lifted * 100:.1f} cm)", plan, grasp)
    return PickUp(name, home, plan, grasp, clearance, goal, log)


def _only_object(query: str, scene) -> str:
    """The one object ``query`` names, or "" when it names several."""
    named = select_objects(query, list(scene.objects.values()))
    return named[0].name if len(named) == 1 else ""
