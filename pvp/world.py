"""The running world a placing episode acts in.

:class:`World` names what a rollout, a takeover, a teaching session and an environment
wrapper need of a world: reset to a start, act and wait, the wrist camera, the TCP pose and
the controller's target, the arm's joints, base and impedance, calls at a fixed rate of world
time (a teaching session's IK and recorder), the gripper command and the fingers' opening,
whether the hand still holds the object, and the placement judgement. PvP collection adds the
motions of a pick-up: smooth moves to a pose, the fingers opened to a width or closed until they
stop, the hand held where it is, the pads' tactile reading and a log of the TCP pose.
:class:`pvp.sim.world.SimWorld` is that world in simulation, its one implementation. Code
written against :class:`World` does not import MuJoCo; a step MuJoCo cannot take comes out as
:class:`~pvp.errors.PhysicsFailure`, never as MuJoCo's own error.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from pvp.placement import PlacementResult

if TYPE_CHECKING:  # plain data types of the simulation's configuration and sensors
    from pvp.sim.config import SceneConfig
    from pvp.sim.controller import Stiffness
    from pvp.sim.sensors import TactileReading


class PoseLog(Protocol):
    """A log of the TCP pose at a fixed rate of world time, started by :meth:`World.log_tcp`."""

    def stop(self) -> tuple[np.ndarray, np.ndarray]:
        """Stop logging; return the times (M+1,) and the TCP poses (M+1, 4, 4)."""


class World(Protocol):
    """What an episode needs of a running world (simulated or, one day, real)."""

    @property
    def scene_config(self) -> SceneConfig:
        """The scene this world is (a start's state means nothing in any other)."""

    @property
    def time(self) -> float:
        """Seconds since the world's clock started."""

    def reset_to(self, state: np.ndarray, target: np.ndarray) -> None:
        """Put the world in a stored state, the arm stiff and its target at ``target`` (4, 4)."""

    def act(self, action: np.ndarray, dt: float) -> None:
        """Execute one relative action ``[dx, dy, dz, rx, ry, rz, gripper]`` over ``dt`` s."""

    def wait(self, seconds: float) -> None:
        """Let time pass, the arm holding its target."""

    def wrist_frame(self) -> np.ndarray:
        """The wrist camera's frame now (H, W, 3) uint8."""

    def tcp_pose(self) -> np.ndarray:
        """The measured TCP pose (4, 4)."""

    def target_pose(self) -> np.ndarray:
        """The controller's TCP target (4, 4): where the next action starts."""

    def gripper_closed(self) -> bool:
        """Whether the gripper is commanded closed."""

    def set_gripper(self, closed: bool) -> None:
        """Command the gripper closed or open (it moves as the next steps run)."""

    def hold_posture(self) -> None:
        """Keep the arm's joints now as the posture the controller holds in its null space."""

    def finger_opening(self) -> float:
        """The fingers' measured opening, m (what a recorded step stores beside the command)."""

    def state(self) -> np.ndarray:
        """The full state, storable and restorable with :meth:`reset_to`."""

    def arm_joints(self) -> np.ndarray:
        """The arm's measured joint angles (7,), rad."""

    def arm_base(self) -> np.ndarray:
        """Where the arm's base stands in the world frame (3,), m."""

    def steer(self, pose: np.ndarray | None, posture: np.ndarray | None = None) -> None:
        """Set the TCP target ``pose`` (4, 4) and null-space ``posture`` (7,); None keeps one."""

    def set_stiffness(self, stiffness: Stiffness) -> None:
        """Switch the arm's impedance."""

    def every(self, rate_hz: float, fn: Callable[[float], None], first: float | None = None) -> Any:
        """Call ``fn(time)`` every ``1 / rate_hz`` s of world time from ``first`` (None: now)."""

    def cancel(self, handle: Any) -> None:
        """Stop a call made by :meth:`every` (a no-op once stopped)."""

    def holds(self, name: str) -> bool:
        """Whether the fingers touch the object."""

    def where(self, name: str) -> PlacementResult:
        """Which target the object is in now, by geometry alone (moves nothing)."""

    def resting(self, name: str) -> PlacementResult:
        """The placement judgement on the world as it is, moving nothing."""

    def judge(self, name: str) -> PlacementResult:
        """The full placement test: open, back the hand away, wait, judge."""

    def move_to(self, pose: np.ndarray, speed: float, settle: float) -> None:
        """Move the target smoothly to ``pose`` (4, 4) at ``speed`` m/s, then wait ``settle`` s."""

    def hold_here(self) -> None:
        """Make the measured TCP pose the target, so the next motion starts where the hand is."""

    def set_gripper_width(self, width: float) -> None:
        """Command each finger open by ``width`` m (they move as the next steps run)."""

    def grip(self) -> None:
        """Close the fingers and let time pass until they stop, on the object or shut."""

    def tactile(self) -> TactileReading:
        """Both finger pads' taxel images now."""

    def log_tcp(self, rate_hz: float) -> PoseLog:
        """Start logging the TCP pose every ``1 / rate_hz`` s of world time, from a sample now."""
