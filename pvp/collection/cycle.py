"""The PvP cycle, one object after another: plan, grasp, retrieve, reverse, place, check.

A cycle that leaves every object at a valid target yields an episode and the next cycle starts
from the scene as it is, as the real system does. One that does not is a failure a person
would have had to fix: it counts an intervention, the scene is reset, the episode discarded.
A grasp that lifts nothing and disturbs nothing is a miss: discarded, no intervention. So is
a grasp tactile regrasping gave up on (the hand lets go before retrieving), and a scan on which
the planner finds no grasp (the robot scans again), if the scene is still in order. After
``misses_before_help`` misses in a row a person steps in: an intervention, and a reset.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Iterator

import mujoco
import numpy as np

from pvp.errors import ConfigError
from pvp.grasping.query import select_objects
from pvp.placement import check_placement, placement_status
from pvp.seeding import CollectionStreams, SeedTree
from pvp.sim.arrangement import restand_plates
from pvp.sim.controller import STIFF
from pvp.sim.robot import SimRobot
from pvp.sim.scene import Scene, build_scene, physics_failure_reason
from pvp.sim.sensors import SceneCamera, TactileSensor, WristCamera

from .config import CollectionConfig
from .place import PLACE_STIFFNESS, execute_actions, place_actions
from .result import CycleResult, Outcome
from .schedule import arrangement, arrangement_index, scheduled_query
from .start import PoseLog, Unretrieved, pick_up

logger = logging.getLogger(__name__)


def collection_scene(cfg: CollectionConfig) -> Scene:
    """Build the run's scene and check that its query names only things to pick up.

    A fixture (the table's dinner plate and coaster, which other objects are placed on) is
    never grasped: the planner proposes grasps on movable objects only, so a run collecting
    with one would fail every cycle.

    Raises:
        UnknownObjectError: The query names nothing in the scene (the message lists it).
        ConfigError: The query names a fixture.
    """
    scene = build_scene(cfg.scene)
    objects = list(scene.objects.values())
    fixtures = [o.name for o in select_objects(cfg.query, objects) if not o.movable]
    if fixtures:
        movable = [o.name for o in objects if o.movable]
        raise ConfigError(
            f"--query {cfg.query!r} names {', '.join(fixtures)}, which other objects are placed "
            f"on and is never picked up; name what to pick up: {', '.join(movable)}"
        )
    return scene


class Collector:
    """Runs PvP cycles on one simulated scene. Use as a context manager (it owns renderers)."""

    def __init__(
        self,
        cfg: CollectionConfig,
        streams: CollectionStreams | None = None,
        scene: Scene | None = None,
        first_episode: int = 0,
    ) -> None:
        """Build the scene (unless given) and the sensors.

        Args:
            cfg: The run's settings.
            streams: Where the randomness comes from; a new run's
                (``SeedTree(cfg.seed).collection()``) when None. The camera's calibration
                depends on the seed alone, so a resumed run sees the same miscalibrated camera.
            scene: A freshly built scene from :func:`collection_scene`, or None to build one.
            first_episode: Episodes the run's dataset already holds: where the object
                schedule and the rack's arrangements start (:mod:`pvp.collection.schedule`).

        Raises:
            UnknownObjectError: The query names nothing in the scene.
        """
        streams = streams if streams is not None else SeedTree(cfg.seed).collection()
        self.cfg = cfg
        self.rng = streams.cycles
        self.scene: Scene = scene if scene is not None else collection_scene(cfg)
        self.robot = SimRobot(self.scene)
        self.home = self.scene.tcp_pose()
        self.camera = SceneCamera(self.scene, streams.calibration, streams.depth_noise)
        self.wrist = WristCamera(self.scene)
        self.tactile = TactileSensor(self.scene)
        self.cycles = 0
        self.misses_in_a_row = 0
        self.episodes = first_episode  # the schedule's counter; each success adds one
        self.arrangement = 0  # the rack stands as built
        self.start_state = self.scene.initial_state  # what an intervention resets to

    def close(self) -> None:
        """Free the renderers."""
        self.camera.close()
        self.wrist.close()

    def __enter__(self) -> Collector:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def reset_scene(self) -> None:
        """What a person does at an intervention: everything back to the start (the rack as
        it is arranged now)."""
        self.robot.reset(self.start_state)
        self.robot.set_stiffness(STIFF)

    def stand_for(self, episode: int) -> None:
        """Re-stand the plates in the arrangement episode ``episode`` is collected from, if
        they stand otherwise (a reset of the scene; the plates settle before the next scan)."""
        index = arrangement_index(self.cfg, episode)
        if index == self.arrangement:
            return
        slots = arrangement(self.cfg, index)
        logger.info("episode %d: plates re-stood in slots %s", episode, slots)
        self.start_state = restand_plates(self.robot, slots)
        self.arrangement = index
        self.reset_scene()

    def query_for(self, episode: int, query: str | None = None) -> str:
        """What the planner is asked for in the cycle that would make episode ``episode``,
        under the run's schedule (``query``: the run's own when None)."""
        query = self.cfg.query if query is None else query
        return scheduled_query(self.cfg.schedule, query, list(self.scene.objects.values()), episode)

    def restart(self, streams: CollectionStreams, first_episode: int = 0) -> None:
        """Start over on new streams from the scene's initial state, as a new collector would
        (the next chunk of a run, from episode ``first_episode`` of the schedule); the camera
        keeps its renderer and draws its errors from the new streams."""
        self.reset_scene()
        self.episodes = first_episode
        self.rng = streams.cycles
        self.camera.draw_errors(streams.calibration, streams.depth_noise)
        self.cycles = 0
        self.misses_in_a_row = 0

    def _all_placed(self) -> tuple[bool, str]:
        for name, obj in self.scene.objects.items():
            if not obj.movable:
                continue
            status = placement_status(self.scene, name)
            if not status.success:
                return False, f"{name}: {status.reason}"
        return True, ""

    def run_cycle(self) -> CycleResult:
        """One full cycle from the scan pose, for the object and the rack the schedule gives
        episode :attr:`episodes`; leaves the scene ready for the next."""
        t0 = time.perf_counter()
        self.cycles += 1
        self.stand_for(self.episodes)
        start = CycleResult("success", "", self.cycles, arrangement=self.arrangement)
        try:
            result = self._attempt(start, self.query_for(self.episodes))
        except mujoco.FatalError as exc:  # a person would re-stand the scene; so does the reset
            reason = physics_failure_reason(exc)
            logger.warning("cycle %d: %s", self.cycles, reason)
            self.reset_scene()
            result = dataclasses.replace(start, outcome="intervention", reason=reason)
        self.episodes += result.outcome == "success"
        self.misses_in_a_row = self.misses_in_a_row + 1 if result.outcome == "miss" else 0
        return dataclasses.replace(result, seconds=time.perf_counter() - t0)

    def cycles_until(self, successes: int) -> Iterator[CycleResult]:
        """Yield cycle results until ``successes`` of them succeeded."""
        done = 0
        while done < successes:
            result = self.run_cycle()
            done += result.outcome == "success"
            yield result

    # ----- the phases of a cycle ---------------------------------------------------------------
    def _attempt(self, result: CycleResult, query: str) -> CycleResult:
        """Pick an object up (plan, grasp, retrieve), then place it by the reversed retrieval."""
        picked = pick_up(self, query, self.rng)
        result = dataclasses.replace(
            result, object_name=picked.object_name, plan=picked.plan, grasp=picked.grasp
        )
        if isinstance(picked, Unretrieved):
            if picked.plan is None:
                logger.warning("cycle %d: %s", result.cycle, picked.reason)
            return self._unretrieved(result, picked.reason)
        result = dataclasses.replace(result, home=picked.home, retrieval=picked.retrieval)
        return self._place(result, picked.clearance, picked.retrieval)

    def _place(self, result: CycleResult, clearance: np.ndarray, log: PoseLog) -> CycleResult:
        """Reverse the log into place actions, roll them out from the clearance pose, judge."""
        cfg, robot, name = self.cfg, self.robot, result.object_name
        actions = place_actions(log, cfg, self.rng)
        robot.set_stiffness(PLACE_STIFFNESS)
        robot.set_target(clearance)
        rollout = execute_actions(robot, actions, cfg.reversal.dt, self.wrist)
        placement = check_placement(robot, name)
        ok, why = self._all_placed()
        result = dataclasses.replace(
            result,
            actions=actions,
            rollout=rollout,
            placement=placement,
            final_position=self.scene.object_pose(name)[:3, 3],
        )
        if placement.success and ok:
            return result
        reason = placement.reason or why
        logger.info("cycle %d: %s misplaced: %s", result.cycle, name, reason)
        self.reset_scene()
        return dataclasses.replace(result, outcome="intervention", reason=reason)

    def _unretrieved(self, result: CycleResult, reason: str) -> CycleResult:
        """The object was not carried off: a miss if the scene is in order and the robot has
        not missed too often in a row, else an intervention."""
        ok, why = self._all_placed()
        limit = self.cfg.misses_before_help
        helped = ok and limit > 0 and self.misses_in_a_row + 1 >= limit
        outcome: Outcome = "miss" if ok and not helped else "intervention"
        if not ok:
            reason = f"{reason}; {why}"
        if helped:
            reason = f"{reason}; {limit} misses in a row, a person stepped in"
        if outcome == "intervention":
            self.reset_scene()
        return dataclasses.replace(result, outcome=outcome, reason=reason)
