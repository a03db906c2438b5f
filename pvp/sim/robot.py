"""The running simulation: a scene, its impedance controller, the gripper, and timed hooks.

Whoever owns a :class:`SimRobot` owns the MjData: every physics step goes through
:meth:`SimRobot.step`, which runs the controller, steps MuJoCo and fires periodic hooks (the
120 Hz pose logger, a 20 Hz view mirror, a 5 Hz recorder) at their own rates in sim time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from pvp.se3 import PoseInterpolator, angle_between
from pvp.sim.controller import CartesianImpedanceController, ControllerConfig, Stiffness
from pvp.sim.panda import FINGER_CLOSED_TARGET, FINGER_OPEN_TARGET, FINGER_TRAVEL
from pvp.sim.scene import Scene


@dataclass(frozen=True)
class MotionResult:
    """How a commanded motion ended.

    Attributes:
        position_error: Distance between TCP and target at the end, metres.
        rotation_error: Angle between TCP and target at the end, radians.
        duration: Simulated seconds the motion took.
    """

    position_error: float
    rotation_error: float
    duration: float


class _Periodic:
    __slots__ = ("period", "next_time", "fn")

    def __init__(self, period: float, start: float, fn: Callable[[float], None]) -> None:
        self.period = period
        self.next_time = start
        self.fn = fn


class PoseLogger:
    """Samples the TCP pose at a fixed rate (120 Hz by default), with sim timestamps."""

    def __init__(self, robot: SimRobot, rate_hz: float = 120.0) -> None:
        self.robot = robot
        self.rate_hz = rate_hz
        self.times: list[float] = []
        self.poses: list[np.ndarray] = []
        self._hook: _Periodic | None = None

    def _sample(self, t: float) -> None:
        self.times.append(t)
        self.poses.append(self.robot.scene.tcp_pose())

    def start(self) -> None:
        """Clear and start logging, with a first sample now."""
        self.times.clear()
        self.poses.clear()
        self._sample(self.robot.time)
        self._hook = self.robot.add_periodic(self.rate_hz, self._sample)
        self._hook.next_time = self.robot.time + 1.0 / self.rate_hz

    def stop(self) -> tuple[np.ndarray, np.ndarray]:
        """Stop logging; return timestamps (M+1,) and poses (M+1, 4, 4)."""
        if self._hook is not None:
            self.robot.remove_periodic(self._hook)
            self._hook = None
        return np.asarray(self.times), np.asarray(self.poses)


class SimRobot:
    """Runs a :class:`Scene` under Cartesian impedance control."""

    def __init__(self, scene: Scene, controller_config: ControllerConfig | None = None) -> None:
        self.scene = scene
        self.model = scene.model
        self.data = scene.data
        self.controller = CartesianImpedanceController(
            scene.model, scene.tcp_site, scene.arm_dof_adr, controller_config
        )
        self._hooks: list[_Periodic] = []
        self._gripper_actuator = scene.model.actuator("gripper").id
        self.gripper_target = FINGER_OPEN_TARGET
        # The drive's set point slews toward the target at a finger speed, as a real gripper's
        # does: closing speed decides how hard the first finger strikes the object.
        self.gripper_speed = 0.05
        self._gripper_cmd = float(self.data.ctrl[self._gripper_actuator])
        self.hold_current_pose()

    # ----- basic stepping ---------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time, seconds."""
        return float(self.data.time)

    @property
    def dt(self) -> float:
        """Physics timestep, seconds."""
        return float(self.model.opt.timestep)

    def add_periodic(self, rate_hz: float, fn: Callable[[float], None]) -> _Periodic:
        """Call ``fn(sim_time)`` every ``1/rate_hz`` simulated seconds, from now."""
        hook = _Periodic(1.0 / rate_hz, self.time, fn)
        self._hooks.append(hook)
        return hook

    def remove_periodic(self, hook: _Periodic) -> None:
        """Stop a hook made by :meth:`add_periodic`."""
        if hook in self._hooks:
            self._hooks.remove(hook)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps with the controller in the loop."""
        d, m = self.data, self.model
        ctrl, compute, grip = d.ctrl, self.controller.compute, self._gripper_actuator
        hooks = self._hooks
        for _ in range(n):
            ctrl[:7] = compute(d)
            delta = self.gripper_target - self._gripper_cmd
            if delta:  # the step's size is looked up only while the fingers move
                max_step = self.gripper_speed * m.opt.timestep
                self._gripper_cmd += min(max(delta, -max_step), max_step)
                ctrl[grip] = self._gripper_cmd
            mujoco.mj_step(m, d)
            if hooks:
                now = d.time
                for hook in hooks:
                    if now >= hook.next_time - 1e-9:
                        hook.next_time += hook.period
                        hook.fn(now)

    def wait(self, seconds: float) -> None:
        """Let time pass with the current targets."""
        self.step(max(1, round(seconds / self.dt)))

    def reset(self, state: np.ndarray | None = None) -> None:
        """Restore a state (the scene's initial one by default) and hold the pose there.

        The clock jumps with the state, so periodic hooks restart from the restored time
        (else a hook due later than that would stay silent until sim time caught up).
        """
        self.scene.set_state(self.scene.initial_state if state is None else state)
        for hook in self._hooks:
            hook.next_time = self.time
        self.gripper_target = float(self.data.ctrl[self._gripper_actuator])
        self._gripper_cmd = self.gripper_target
        self.hold_current_pose()

    # ----- commands ----------------------------------------------------------------------------
    def hold_current_pose(self) -> None:
        """Make the current TCP pose the target (no jump when switching)."""
        self.controller.set_target(self.scene.tcp_pose())

    def set_stiffness(self, stiffness: Stiffness) -> None:
        """Switch the impedance (e.g. to minimal for compliant grasping)."""
        self.controller.set_stiffness(stiffness)

    def set_target(self, pose: np.ndarray) -> None:
        """Set the TCP target directly (teleoperation; no interpolation)."""
        self.controller.set_target(pose)

    def set_target_pos_quat(self, pos: np.ndarray, quat: np.ndarray) -> None:
        """Set the TCP target from a position and a quaternion (w, x, y, z): cheaper than a
        4x4 pose for targets that change at every step."""
        self.controller.set_target_pos_quat(pos, quat)

    def move_to(
        self,
        pose: np.ndarray,
        speed: float = 0.15,
        angular_speed: float = 0.8,
        settle: float = 0.3,
        start: np.ndarray | None = None,
    ) -> MotionResult:
        """Move the target from ``start`` (default: the current target) to ``pose``.

        Translation is interpolated linearly and rotation by slerp, at the given speeds (m/s,
        rad/s); then the target rests for ``settle`` seconds.
        """
        c = self.controller
        if start is None:
            start = np.eye(4)
            start[:3, :3] = c.target_rot
            start[:3, 3] = c.target_pos
        dist = float(np.linalg.norm(pose[:3, 3] - start[:3, 3]))
        angle = angle_between(start[:3, :3], pose[:3, :3])
        duration = max(dist / speed, angle / angular_speed, 2 * self.dt)
        steps = max(1, math.ceil(duration / self.dt))
        t0 = self.time
        # Smooth (minimum-jerk-like) timing keeps the start and stop free of jolts.
        s = np.arange(1, steps + 1) / steps
        positions, quats = PoseInterpolator(start, pose).pos_quats(s * s * (3.0 - 2.0 * s))
        for pos, quat in zip(positions, quats, strict=True):
            c.set_target_pos_quat(pos, quat)
            self.step()
        self.wait(settle)
        tcp = self.scene.tcp_pose()
        return MotionResult(
            float(np.linalg.norm(tcp[:3, 3] - pose[:3, 3])),
            angle_between(tcp[:3, :3], pose[:3, :3]),
            self.time - t0,
        )

    def set_gripper(self, closed: bool) -> None:
        """Command the gripper without waiting."""
        self.gripper_target = FINGER_CLOSED_TARGET if closed else FINGER_OPEN_TARGET

    def actuate_gripper(self, closed: bool, timeout: float = 1.0) -> float:
        """Close or open the gripper and wait until the fingers stop; returns the opening."""
        self.set_gripper(closed)
        adr = self.scene.finger_qpos_adr[0]
        dof = self.model.jnt_dofadr[self.model.joint("finger_left").id]
        self.wait(0.06)
        t_end = self.time + timeout
        while self.time < t_end:
            self.wait(0.02)
            moving = abs(self.data.qvel[dof]) > 0.002
            at_end = (not closed) and self.data.qpos[adr] > FINGER_TRAVEL - 5e-4
            if not moving or at_end:
                break
        return self.scene.finger_opening()
