"""Teleoperation latency and real-time factor of a teaching session.

Latency: sim seconds from a new handle pose (a 5 cm step) until the TCP is within 5 mm of it,
over steps in six directions. Real-time factor: simulated seconds per wall second while
teaching (IK every 20 ms, recording with the wrist camera at 5 Hz, the handle streamed at
50 Hz), against a baseline of the same physics with the controller alone (no IK, no camera).

    python benchmarks/teleop_latency.py
"""

from __future__ import annotations

import time

import numpy as np

import pvp  # noqa: F401  (MUJOCO_GL before mujoco)
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene
from pvp.sim.world import SimWorld
from teleop.session import TeachingSession

STEP = 0.05
TOLERANCE = 0.005


def latency(session: TeachingSession, robot: SimRobot) -> list[float]:
    out = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            session.advance(0.5)
            target = robot.scene.tcp_pose()
            target[axis, 3] += sign * STEP
            session.set_target(target)
            t0 = robot.time
            while np.linalg.norm(robot.scene.tcp_pose()[:3, 3] - target[:3, 3]) > TOLERANCE:
                robot.step()
                if robot.time - t0 > 5.0:
                    break
            out.append(robot.time - t0)
    return out


def realtime_factor(robot: SimRobot, session: TeachingSession | None, seconds: float) -> float:
    start = robot.scene.tcp_pose()
    t_sim0, t0 = robot.time, time.perf_counter()
    if session is not None:
        session.start_recording()
    n = round(seconds / 0.02)
    for k in range(n):
        if session is not None:  # a slow circular drag, as a hand would
            target = start.copy()
            a = 2 * np.pi * k / n
            target[:3, 3] += 0.05 * np.array([np.cos(a) - 1.0, np.sin(a), 0.0])
            session.set_target(target)
        robot.wait(0.02)
    if session is not None:
        session.stop_recording()
    return (robot.time - t_sim0) / (time.perf_counter() - t0)


def main() -> None:
    robot = SimRobot(build_scene())
    robot.wait(0.1)  # compiled code loads at its first call: keep that out of the baseline
    baseline = realtime_factor(robot, None, 3.0)
    session = TeachingSession(SimWorld(robot))
    lat = latency(session, robot)
    rtf = realtime_factor(robot, session, 5.0)
    session.close()
    session.world.close()
    print(
        f"latency (5 cm step -> TCP within 5 mm), sim time: mean {np.mean(lat) * 1e3:.0f} ms, "
        f"max {np.max(lat) * 1e3:.0f} ms over {len(lat)} steps"
    )
    print(f"real-time factor while teaching: {rtf:.2f}x (must be >= 1)")
    print(f"baseline (controller only, no IK, no camera): {baseline:.2f}x")
    print(f"teaching / baseline: {rtf / baseline:.2f}")


if __name__ == "__main__":
    main()
