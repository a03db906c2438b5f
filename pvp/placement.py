"""The one success test for placing, shared by PvP collection, teaching and policy evaluation.

An object is placed when it rests in a valid target (a rack slot for a plate; the dinner plate
for the bowl; the coaster for the cup) after the gripper has opened and the hand has backed
away, and it stays there, nearly still, for ``stable_time`` seconds of simulation. This module
holds the test's thresholds and its verdict, :class:`PlacementResult`; the simulated scene is
measured against them in :mod:`pvp.sim.placement`.
"""

from __future__ import annotations

from dataclasses import dataclass

from pvp.outcomes import PLACEMENT_FAULTS, FailureMode

PLATE_MAX_TILT_DEG = 30.0  # from vertical; the rack holds plates at about 10 degrees
PLATE_MAX_RIM_LIFT = 0.01  # the rim's lowest point may be at most this far above the rails
UPRIGHT_MAX_TILT_DEG = 20.0  # bowl and cup
ON_TOP_MAX_GAP = 0.025  # vertical gap between a vessel's bottom and its support
MAX_REST_SPEED = 0.02  # m/s: slower counts as resting
MIN_LIFT = 0.05  # m an object must rise with the hand to count as carried off
TOUCH_GAP = 0.001  # m: geoms this close touch (resting contacts sit at about zero)


@dataclass(frozen=True)
class PlacementResult:
    """Whether an object is placed, where, and if not, why.

    Attributes:
        success: True if the object rests in a valid target.
        target: Name of the target (e.g. ``slot_3`` or ``coaster``), or None.
        reason: A short explanation for people (empty on success).
        fault: The kind of failure (None on success), one of
            :data:`~pvp.outcomes.PLACEMENT_FAULTS`: the words of ``reason`` may change, the
            mode statistics count may not.
    """

    success: bool
    target: str | None
    reason: str = ""
    fault: FailureMode | None = None

    def __post_init__(self) -> None:
        if self.success == (self.fault is not None) or (
            self.fault is not None and self.fault not in PLACEMENT_FAULTS
        ):
            raise ValueError(f"a placement result needs a fault exactly when it failed: {self}")
