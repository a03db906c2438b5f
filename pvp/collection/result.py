"""What one PvP cycle did, typed from the grasp plan to the placement, and the episode it yields."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from pvp.dataset import AttrValue, EpisodeData
from pvp.errors import PvpError
from pvp.grasping.antipodal import GraspPlan
from pvp.placement import PlacementResult
from pvp.reversal import GRIPPER_CLOSED

from .grasp import GraspOutcome
from .place import Rollout
from .start import PoseLog

Outcome = Literal["success", "intervention", "miss"]


@dataclass(frozen=True)
class CycleResult:
    """One cycle: what happened in each phase it reached, and the demo on success.

    Attributes:
        outcome: ``"success"``, ``"intervention"`` or ``"miss"``.
        reason: Why it failed (empty on success).
        cycle: The cycle's number in its run of cycles, from 1.
        object_name: The object grasped (empty when no grasp was planned).
        home: Where it stood before the grasp: a rack slot (``slot_3``) or, on the table,
            its support (empty when no grasp was planned).
        arrangement: Which arrangement of the rack the cycle ran in (0: as built;
            :func:`~pvp.collection.schedule.arrangement_index`).
        plan: The grasp plan (None when none was found).
        grasp: How the grasping phase ended.
        retrieval: The retrieval's pose log.
        placement: The placement test after the place rollout.
        final_position: (3,) where the object rests after the place rollout (world, m).
        actions: (T, 7) the place actions (after a retrieval that lifted the object).
        rollout: The place rollout's recording.
        seconds: Wall time of the cycle.
    """

    outcome: Outcome
    reason: str
    cycle: int
    object_name: str = ""
    home: str = ""
    arrangement: int = 0
    plan: GraspPlan | None = None
    grasp: GraspOutcome | None = None
    retrieval: PoseLog | None = None
    placement: PlacementResult | None = None
    final_position: np.ndarray | None = None
    actions: np.ndarray | None = None
    rollout: Rollout | None = None
    seconds: float = 0.0

    @property
    def regrasps(self) -> int:
        """TR regrasps made (0 when no grasp was attempted)."""
        return self.grasp.regrasps if self.grasp is not None else 0

    def episode_attrs(self) -> dict[str, AttrValue]:
        """The dataset's episode attributes of what this cycle reached, as the file names them."""
        attrs: dict[str, AttrValue] = {}
        if self.plan is not None and self.grasp is not None:
            attrs.update(
                {
                    "object": self.plan.object_name,
                    "num_candidates": self.plan.num_candidates,
                    "num_pruned": self.plan.num_pruned,
                    "regrasps": self.grasp.regrasps,
                    "tactile_status": self.grasp.status,
                    "taxels_left": self.grasp.active_taxels[0],
                    "taxels_right": self.grasp.active_taxels[1],
                }
            )
        if self.home:
            attrs["slot"] = self.home
        attrs["arrangement"] = self.arrangement
        attrs["cycle"] = self.cycle
        if self.retrieval is not None:
            attrs["retrieval_seconds"] = self.retrieval.seconds
            attrs["retrieval_samples"] = self.retrieval.samples
        if self.placement is not None and self.final_position is not None:
            x, y, z = (float(v) for v in self.final_position)
            attrs.update(
                {
                    "placed": self.placement.success,
                    "placed_target": self.placement.target or "",
                    "placed_x": x,
                    "placed_y": y,
                    "placed_z": z,
                }
            )
        return attrs

    def episode(self) -> EpisodeData:
        """The place demonstration of a successful cycle, in the dataset's layout.

        ``obs/gripper`` is the gripper *command* in force when the frame was taken (1 closed,
        0 open), as kinesthetic demos store it; the measured opening is
        ``obs/finger_opening``.

        Raises:
            PvpError: The cycle did not succeed, so it has no demonstration.
        """
        if self.outcome != "success" or self.actions is None or self.rollout is None:
            raise PvpError(f"cycle {self.cycle} ended in {self.outcome}: it has no episode")
        r = self.rollout
        command = np.concatenate([[GRIPPER_CLOSED], self.actions[:-1, 6]])[:, None]
        obs = {
            "wrist_rgb": r.frames,
            "ee_pose": r.ee_pose,
            "gripper": command.astype(float),
            "finger_opening": r.gripper,
            "target_pose": r.target_pose,
        }
        return EpisodeData(self.actions, r.states, obs, self.episode_attrs())
