"""The running simulation: a scene, its impedance controller, the gripper, and timed hooks.

Whoever owns a :class:`SimRobot` owns the MjData: every physics step goes through
:meth:`SimRobot.step`, which steps MuJoCo with the controller inside its step
(:mod:`pvp.sim.control_callback`) and fires periodic hooks (the 120 Hz pose logger, a 20 Hz
view mirror, a 5 Hz recorder) at their own rates in sim time. A motion whose target changes
at every step goes through :meth:`SimRobot.follow`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pvp.se3 import PoseInterpolator, angle_between
from pvp.sim.control_callback import StepRunner
from pvp.sim.controller import CartesianImpedanceController, ControllerConfig, Stiffness
from pvp.sim.panda import FINGER_CLOSED_TARGET, FINGER_OPEN_TARGET, FINGER_TRAVEL
from pvp.sim.scene import Scene

# The most steps handed to MuJoCo at once: a Ctrl-C is seen between runs, so within 0.1 s.
MAX_STEPS_AT_ONCE = 500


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
        self._runner = StepRunner(self.model, self.data, self.controller, self._gripper_actuator)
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
        """Advance ``n`` physics steps with the controller in the loop, firing each periodic
        hook right after the step at which it falls due."""
        while n > 0:
            k = self._steps_until_a_hook(min(n, MAX_STEPS_AT_ONCE))
            max_step = self.gripper_speed * self.model.opt.timestep
            try:
                self._runner.run(k, self.gripper_target, self._gripper_cmd, max_step)
            finally:
                self._gripper_cmd = self._runner.gripper_cmd
            n -= k
            if self._hooks:
                self._fire_due_hooks()

    def _steps_until_a_hook(self, n: int) -> int:
        """Steps up to and including the first at which a hook falls due (at most ``n``).

        MuJoCo advances its clock by adding the timestep, and so does this count, so it
        stops at the very step at which checking the clock after every step would.
        """
        if not self._hooks:
            return n
        due = min(hook.next_time for hook in self._hooks) - 1e-9
        now, dt = float(self.data.time), float(self.model.opt.timestep)
        for k in range(1, n + 1):
            now += dt
            if now >= due:
                return k
        return n

    def _fire_due_hooks(self) -> None:
        now = self.data.time
        for hook in self._hooks:  # as the per-step loop did: a hook may drop another
            if now >= hook.next_time - 1e-9:
                hook.next_time += hook.period
                hook.fn(now)

    def follow(self, positions: np.ndarray, quats: np.ndarray) -> None:
        """Step once per row, each step with its row as the TCP target (positions (S, 3),
        quaternions (S, 4), w first): a motion sampled at the physics rate."""
        if len(positions) == 0:
            return
        self._runner.follow(positions, quats)
        self.controller.set_target_pos_quat(positions[0], quats[0])
        try:
            self.step(len(positions))
        finally:  # a step that raised leaves the target at the row it had reached
            self._runner.stop_following()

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
        self.follow(positions, quats)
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
