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

import numpy as np

from pvp.errors import PhysicsFailure
from pvp.seeding import CollectionStreams
from pvp.sim.scene import physics_guard

from .bundle import SimBundle
from .place import PLACE_STIFFNESS, execute_actions, place_actions
from .result import CycleResult, Outcome
from .start import PoseLog, Unretrieved, pick_up

logger = logging.getLogger(__name__)


class PvPCycle:
    """Runs PvP cycles on one :class:`~pvp.collection.bundle.SimBundle` (which its caller
    makes and closes): plan, grasp, retrieve, reverse, place, check, again."""

    def __init__(self, bundle: SimBundle, first_episode: int = 0) -> None:
        """Start counting cycles on ``bundle``.

        Args:
            bundle: The scene, robot and sensors; its generator draws the cycles.
            first_episode: Episodes the run's dataset already holds: where the object
                schedule and the rack's arrangements start (:mod:`pvp.collection.schedule`).
        """
        self.bundle = bundle
        self.cfg = bundle.cfg
        self.cycles = 0
        self.misses_in_a_row = 0
        self.episodes = first_episode  # the schedule's counter; each success adds one

    def restart(self, streams: CollectionStreams, first_episode: int = 0) -> None:
        """Start over on new streams from the scene's initial state, as a new cycle on a new
        bundle would (the next chunk of a run, from episode ``first_episode`` of the schedule)."""
        self.bundle.restart(streams)
        self.episodes = first_episode
        self.cycles = 0
        self.misses_in_a_row = 0

    def _all_placed(self) -> tuple[bool, str]:
        for name, obj in self.bundle.scene.objects.items():
            if not obj.movable:
                continue
            status = self.bundle.world.where(name)
            if not status.success:
                return False, f"{name}: {status.reason}"
        return True, ""

    def run_cycle(self) -> CycleResult:
        """One full cycle from the scan pose, for the object and the rack the schedule gives
        episode :attr:`episodes`; leaves the scene ready for the next."""
        t0 = time.perf_counter()
        self.cycles += 1
        bundle = self.bundle
        bundle.stand_for(self.episodes)
        start = CycleResult("success", "", self.cycles, arrangement=bundle.arrangement)
        try:
            with physics_guard():
                result = self._attempt(start, bundle.query_for(self.episodes))
        except PhysicsFailure as exc:  # a person would re-stand the scene; so does the reset
            reason = str(exc)
            logger.warning("cycle %d: %s", self.cycles, reason)
            bundle.reset_scene()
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
        picked = pick_up(self.bundle, query, self.bundle.rng)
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
        cfg, bundle, name = self.cfg, self.bundle, result.object_name
        world = bundle.world
        actions = place_actions(log, cfg, bundle.rng)
        world.set_stiffness(PLACE_STIFFNESS)
        world.steer(clearance)
        rollout = execute_actions(world, actions, cfg.reversal.dt, with_frames=True)
        placement = world.judge(name)
        ok, why = self._all_placed()
        result = dataclasses.replace(
            result,
            actions=actions,
            rollout=rollout,
            placement=placement,
            final_position=bundle.scene.object_pose(name)[:3, 3],
        )
        if placement.success and ok:
            return result
        reason = placement.reason or why
        logger.info("cycle %d: %s misplaced: %s", result.cycle, name, reason)
        bundle.reset_scene()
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
            self.bundle.reset_scene()
        return dataclasses.replace(result, outcome=outcome, reason=reason)
