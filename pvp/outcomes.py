"""Why an episode failed: one vocabulary from the placement test to the statistics.

The placement test (:mod:`pvp.placement`) names the faults it finds, a rollout
(:mod:`pvp.evaluation.rollout`) adds the ways an episode can end before it is judged, and the
statistics and reports count records by the same members, in the order listed here.
"""

from __future__ import annotations

from enum import StrEnum

from pvp.errors import ConfigError


class FailureMode(StrEnum):
    """How a rollout failed; its value is the word eval.json and results.json store.

    The values may not change: files already written hold them. The order is the order
    summaries and tables list the modes in.
    """

    WRONG_ANGLE = "wrong angle"  # tilted past the placement test's limit
    MISPLACED = "misplaced"  # outside every valid target
    NOT_RESTING = "not resting"  # still moving, still held, or off its support's surface
    SLOT_TAKEN = "slot taken"  # placed, but where another object stood at the start
    GRIPPER_NEVER_OPENED = "gripper never opened"
    DROPPED = "dropped"  # fell from a closed hand before any opening
    EARLY_RELEASE = "early release"  # fell after an opening the policy took back
    TIMEOUT = "timeout"  # opened, but never for long enough before the horizon
    PHYSICS_FAILURE = "physics failure"  # MuJoCo could not step the episode


# The modes the placement test itself finds; the others end an episode before it is judged.
PLACEMENT_FAULTS = frozenset(
    {FailureMode.WRONG_ANGLE, FailureMode.MISPLACED, FailureMode.NOT_RESTING}
)
# Modes of an episode the horizon cut off rather than the policy's release or a loss.
TRUNCATING = frozenset({FailureMode.TIMEOUT, FailureMode.GRIPPER_NEVER_OPENED})


def failure_mode(value: str | None) -> FailureMode | None:
    """The mode a stored word names; None for "" or None (a success).

    Raises:
        ConfigError: The word names no mode (a record of another version).
    """
    if value is None or value == "":
        return None
    try:
        return FailureMode(value)
    except ValueError:
        valid = ", ".join(FailureMode)
        raise ConfigError(f"unknown failure mode {value!r}: valid are {valid}") from None
