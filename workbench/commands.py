"""Commands the teaching view sends to the simulation thread.

Plain frozen values: the view's callbacks build them and put them on a queue; the thread that
owns ``MjData`` takes them off and applies them. Nothing here refers to simulation state.
"""

from __future__ import annotations

import queue
from dataclasses import dataclass


@dataclass(frozen=True)
class RecordCmd:
    """Start recording a kinesthetic demonstration."""


@dataclass(frozen=True)
class StopSaveCmd:
    """Stop recording and save the episode."""


@dataclass(frozen=True)
class DiscardCmd:
    """Stop recording and drop the episode."""


@dataclass(frozen=True)
class TakeOverCmd:
    """End the policy's control of a rollout: the arm follows the handle from the next step."""


@dataclass(frozen=True)
class GripperCmd:
    """Command the gripper.

    Attributes:
        closed: True to close the fingers, False to open them.
    """

    closed: bool


@dataclass(frozen=True)
class ResetCmd:
    """Reset the scene with a plate held or placed as chosen in the GUI.

    Attributes:
        plate: Name of the selected plate.
        slot: Name of the selected rack slot.
    """

    plate: str
    slot: str


@dataclass(frozen=True)
class HandleCmd:
    """The user dragged the TCP handle to a new pose (world frame).

    Attributes:
        position: (x, y, z) in metres.
        wxyz: Unit quaternion (w, x, y, z).
    """

    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]


TeachCommand = (
    RecordCmd | StopSaveCmd | DiscardCmd | TakeOverCmd | GripperCmd | ResetCmd | HandleCmd
)
"""Any command the teaching view can emit."""


def drain(commands: queue.Queue[TeachCommand]) -> list[TeachCommand]:
    """Take every queued command without blocking, coalescing handle drags.

    A drag sends a :class:`HandleCmd` per mouse move; only the newest pose of each unbroken run
    matters to the IK target, so a run is reduced to its last element. Other commands keep
    their order relative to the drags.

    Args:
        commands: The view's command queue.

    Returns:
        The commands in arrival order, runs of :class:`HandleCmd` collapsed to the last one.
    """
    out: list[TeachCommand] = []
    while True:
        try:
            cmd = commands.get_nowait()
        except queue.Empty:
            return out
        if isinstance(cmd, HandleCmd) and out and isinstance(out[-1], HandleCmd):
            out[-1] = cmd
        else:
            out.append(cmd)
