"""The PvP cycle, one object after another: plan, grasp, retrieve, reverse, place, check.

A cycle that leaves every object at a valid target yields an episode and the next cycle starts
from the scene as it is, as the real system does. One that does not is a failure a person
would have had to fix: it counts an intervention, the scene is reset, the episode discarded.
A grasp that lifts nothing and disturbs nothing is a miss: discarded, no intervention. So is
a grasp tactile regrasping gave up on (the hand lets go before retrieving), if the scene is
still in order.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from pvp.grasping.antipodal import GraspPlan
from pvp.grasping.query import select_objects
from pvp.placement import check_placement, placement_status
from pvp.sim.controller import STIFF
from pvp.sim.robot import SimRobot
from pvp.sim.scene import Scene, build_scene
from pvp.sim.sensors import SceneCamera, TactileSensor, WristCamera

from .config import CollectionConfig
from .grasp import GraspOutcome
from .place import PLACE_STIFFNESS, Rollout, execute_actions, place_actions
from .start import Unretrieved, pick_up

logger = logging.getLogger(__name__)

Outcome = Literal["success", "intervention", "miss"]


@dataclass
class CycleResult:
    """One cycle: the demo (on success) and what happened.

    Attributes:
        outcome: ``"success"``, ``"intervention"`` or ``"miss"``.
        reason: Why it failed (empty on success).
        object_name: The object grasped.
        actions: (T, 7) the place actions (on success and intervention).
        rollout: The recording.
        attrs: Scalars for the dataset's episode attributes.
        seconds: Wall time of the cycle.
    """

    outcome: Outcome
    reason: str
    object_name: str
    actions: np.ndarray | None = None
    rollout: Rollout | None = None
    attrs: dict = field(default_factory=dict)
    seconds: float = 0.0


class Collector:
    """Runs PvP cycles on one simulated scene. Use as a context manager (it owns renderers)."""

    def __init__(self, cfg: CollectionConfig, rng: np.random.Generator | None = None) -> None:
        """Build the scene and sensors.

        Args:
            cfg: The run's settings.
            rng: Source of the per-cycle randomness (default: seeded by ``cfg.seed``). The
                camera's calibration error depends on ``cfg.seed`` alone, so a resumed run
                sees the same miscalibrated camera.
        """
        self.cfg = cfg
        self.rng = rng if rng is not None else np.random.default_rng(cfg.seed)
        self.scene: Scene = build_scene(cfg.scene)
        select_objects(cfg.query, list(self.scene.objects.values()))  # bad queries fail now
        self.robot = SimRobot(self.scene)
        self.home = self.scene.tcp_pose()
        # The calibration error is drawn once, as a real calibration is done once.
        self.camera = SceneCamera(self.scene, np.random.default_rng([cfg.seed, 0xCA11B]))
        self.wrist = WristCamera(self.scene)
        self.tactile = TactileSensor(self.scene)
        self.cycles = 0

    def close(self) -> None:
        """Free the renderers."""
        self.camera.close()
        self.wrist.close()

    def __enter__(self) -> Collector:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def reset_scene(self) -> None:
        """What a person does at an intervention: everything back to the start."""
        self.robot.reset()
        self.robot.set_stiffness(STIFF)

    def _all_placed(self) -> tuple[bool, str]:
        for name, obj in self.scene.objects.items():
            if not obj.movable:
                continue
            status = placement_status(self.scene, name)
            if not status.success:
                return False, f"{name}: {status.reason}"
        return True, ""

    def _grasp_attrs(self, plan: GraspPlan, grasp: GraspOutcome) -> dict:
        return {
            "object": plan.object_name,
            "num_candidates": plan.num_candidates,
            "num_pruned": plan.num_pruned,
            "regrasps": grasp.regrasps,
            "tactile_status": grasp.status,
            "taxels_left": grasp.active_taxels[0],
            "taxels_right": grasp.active_taxels[1],
            "cycle": self.cycles,
        }

    def _unretrieved(self, name: str, reason: str, attrs: dict, t0: float) -> CycleResult:
        """The object was not carried off: a miss if the scene is in order, else an intervention."""
        ok, why = self._all_placed()
        outcome: Outcome = "miss" if ok else "intervention"
        if not ok:
            reason = f"{reason}; {why}"
            self.reset_scene()
        return CycleResult(outcome, reason, name, attrs=attrs, seconds=time.perf_counter() - t0)

    def run_cycle(self) -> CycleResult:
        """One full cycle from the scan pose; leaves the scene ready for the next."""
        t0 = time.perf_counter()
        cfg, robot, scene = self.cfg, self.robot, self.scene
        self.cycles += 1
        picked = pick_up(self, cfg.query, self.rng)
        if isinstance(picked, Unretrieved) and picked.plan is None:
            logger.warning("cycle %d: %s; resetting", self.cycles, picked.reason)
            self.reset_scene()
            return CycleResult("intervention", picked.reason, "", seconds=time.perf_counter() - t0)
        attrs = self._grasp_attrs(picked.plan, picked.grasp)
        name = picked.object_name
        if isinstance(picked, Unretrieved):
            return self._unretrieved(name, picked.reason, attrs, t0)
        times, poses, clearance = picked.times, picked.poses, picked.clearance
        attrs["retrieval_seconds"] = float(times[-1] - times[0])
        attrs["retrieval_samples"] = len(times)
        actions = place_actions(times, poses, cfg, self.rng)
        robot.set_stiffness(PLACE_STIFFNESS)
        robot.set_target(clearance)
        rollout = execute_actions(robot, actions, cfg.reversal.dt, self.wrist)
        result = check_placement(robot, name)
        ok, why = self._all_placed()
        final = scene.object_pose(name)[:3, 3]
        attrs.update(
            {
                "placed": result.success,
                "placed_target": result.target or "",
                "placed_x": float(final[0]),
                "placed_y": float(final[1]),
                "placed_z": float(final[2]),
            }
        )
        if result.success and ok:
            return CycleResult(
                "success", "", name, actions, rollout, attrs, time.perf_counter() - t0
            )
        reason = result.reason or why
        logger.info("cycle %d: %s misplaced: %s", self.cycles, name, reason)
        self.reset_scene()
        return CycleResult(
            "intervention", reason, name, actions, rollout, attrs, time.perf_counter() - t0
        )

    def cycles_until(self, successes: int) -> Iterator[CycleResult]:
        """Yield cycle results until ``successes`` of them succeeded."""
        done = 0
        while done < successes:
            result = self.run_cycle()
            done += result.outcome == "success"
            yield result
