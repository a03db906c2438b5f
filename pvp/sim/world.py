"""The :class:`~pvp.world.World` on MuJoCo: a simulated robot, its wrist camera and tactile pads.

A step MuJoCo cannot take comes out of a :class:`SimWorld` as
:class:`~pvp.errors.PhysicsFailure`, never as MuJoCo's own error.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from pvp.placement import PlacementResult
from pvp.sim.actions import apply_action, controller_target
from pvp.sim.config import SceneConfig
from pvp.sim.controller import STIFF, Stiffness
from pvp.sim.panda import FINGER_CLOSED_TARGET, FINGER_OPEN_TARGET
from pvp.sim.placement import check_placement, placement_now, placement_status, touches_fingers
from pvp.sim.robot import PoseLogger, SimRobot
from pvp.sim.scene import Scene, build_scene, physics_guard
from pvp.sim.sensors import TactileReading, TactileSensor, WristCamera


class SimWorld:
    """:class:`~pvp.world.World` on MuJoCo: a simulated robot, its wrist camera and tactile pads.

    Use as a context manager, or call :meth:`close`: the camera holds a renderer.
    """

    def __init__(
        self,
        robot: SimRobot,
        wrist: WristCamera | None = None,
        tactile: TactileSensor | None = None,
    ) -> None:
        self.robot = robot
        self._wrist = wrist
        self._own_wrist = False
        self._tactile = tactile

    @classmethod
    def build(cls, config: SceneConfig) -> SimWorld:
        """A world on a scene freshly built from ``config`` (its wrist camera made on first use)."""
        return cls.on(build_scene(config))

    @classmethod
    def on(cls, scene: Scene) -> SimWorld:
        """A world running ``scene`` under a new robot (its wrist camera made on first use)."""
        return cls(SimRobot(scene))

    @property
    def wrist(self) -> WristCamera:
        """The wrist camera (made on first use when none was given: it holds a renderer)."""
        if self._wrist is None:
            self._wrist, self._own_wrist = WristCamera(self.robot.scene), True
        return self._wrist

    @property
    def scene(self) -> Scene:
        """The simulated scene (for code that draws it: videos, the browser view)."""
        return self.robot.scene

    @property
    def scene_config(self) -> SceneConfig:
        return self.robot.scene.config

    @property
    def time(self) -> float:
        return self.robot.time

    def reset_to(self, state: np.ndarray, target: np.ndarray) -> None:
        self.robot.reset(np.asarray(state))
        self.robot.set_stiffness(STIFF)
        self.robot.set_target(np.asarray(target))

    def act(self, action: np.ndarray, dt: float) -> None:
        self._guarded(apply_action, self.robot, action, dt)

    def wait(self, seconds: float) -> None:
        self._guarded(self.robot.wait, seconds)

    def wrist_frame(self) -> np.ndarray:
        return self.wrist.rgb()

    def tcp_pose(self) -> np.ndarray:
        return self.robot.scene.tcp_pose()

    def target_pose(self) -> np.ndarray:
        return controller_target(self.robot)

    def finger_opening(self) -> float:
        return self.robot.scene.finger_opening()

    def set_gripper(self, closed: bool) -> None:
        self.robot.set_gripper(closed)

    def hold_posture(self) -> None:
        scene = self.robot.scene
        self.robot.controller.posture[:] = scene.data.qpos[scene.arm_qpos_adr]

    def gripper_closed(self) -> bool:
        # After a reset the set point is the restored drive's, near (not at) either end.
        target = self.robot.gripper_target
        return abs(target - FINGER_CLOSED_TARGET) < abs(target - FINGER_OPEN_TARGET)

    def state(self) -> np.ndarray:
        return self.robot.scene.get_state()

    def arm_joints(self) -> np.ndarray:
        scene = self.robot.scene
        return scene.data.qpos[scene.arm_qpos_adr].copy()

    def arm_base(self) -> np.ndarray:
        return np.array(self.robot.scene.model.body("link0").pos, dtype=float)

    def steer(self, pose: np.ndarray | None, posture: np.ndarray | None = None) -> None:
        if pose is not None:
            self.robot.set_target(np.asarray(pose))
        if posture is not None:
            self.robot.controller.posture[:] = posture

    def set_stiffness(self, stiffness: Stiffness) -> None:
        self.robot.set_stiffness(stiffness)

    def every(self, rate_hz: float, fn: Callable[[float], None], first: float | None = None) -> Any:
        hook = self.robot.add_periodic(rate_hz, fn)
        if first is not None:
            hook.next_time = first
        return hook

    def cancel(self, handle: Any) -> None:
        self.robot.remove_periodic(handle)

    def holds(self, name: str) -> bool:
        return touches_fingers(self.robot.scene, name)

    def where(self, name: str) -> PlacementResult:
        return placement_status(self.robot.scene, name)

    def resting(self, name: str) -> PlacementResult:
        return placement_now(self.robot.scene, name)

    def judge(self, name: str) -> PlacementResult:
        return self._guarded(check_placement, self.robot, name)

    def move_to(self, pose: np.ndarray, speed: float, settle: float) -> None:
        self._guarded(self.robot.move_to, pose, speed=speed, settle=settle)

    def hold_here(self) -> None:
        self.robot.hold_current_pose()

    def set_gripper_width(self, width: float) -> None:
        self.robot.gripper_target = width

    def grip(self) -> None:
        self._guarded(self.robot.actuate_gripper, True)

    def tactile(self) -> TactileReading:
        if self._tactile is None:
            self._tactile = TactileSensor(self.robot.scene)
        return self._tactile.read()

    def log_tcp(self, rate_hz: float) -> PoseLogger:
        log = PoseLogger(self.robot, rate_hz)
        log.start()
        return log

    @staticmethod
    def _guarded(fn, *args, **kwargs):
        """Run ``fn``; MuJoCo's fatal error becomes the project's (the next reset recovers)."""
        with physics_guard():
            return fn(*args, **kwargs)

    def close(self) -> None:
        """Free the camera's renderer if this world made it."""
        if self._own_wrist and self._wrist is not None:
            self._wrist.close()
            self._wrist, self._own_wrist = None, False

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
