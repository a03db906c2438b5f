"""Simulation speed of the dish-rack scene, each figure against a baseline in the same run.

1. Raw ``mj_step`` rate against the rate with the impedance controller, the 120 Hz pose log,
   the tactile pads and the 5 Hz wrist camera in the loop (the collection loop's cost).
2. Wrist-camera (128x128) render cost at our headless settings against MuJoCo's defaults
   (4x multisampling, shadows, reflections).
3. Wrist and scene camera cost with the plates and the rack drawn as one mesh per colour
   (``SceneConfig.render_meshes``, the default) against drawing their primitives.

Run: ``python benchmarks/sim_speed.py [--seconds 4]``
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from pvp.sim.config import SceneConfig  # noqa: E402
from pvp.sim.robot import PoseLogger, SimRobot  # noqa: E402
from pvp.sim.scene import build_scene  # noqa: E402
from pvp.sim.sensors import SceneCamera, TactileSensor, WristCamera  # noqa: E402


def raw_steps_per_second(seconds: float) -> float:
    scene = build_scene()
    m, d = scene.model, scene.data
    d.ctrl[:7] = d.qfrc_bias[scene.arm_dof_adr]  # hold roughly still without a controller
    n = int(seconds / m.opt.timestep)
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, n)  # no Python between the steps, as in SimRobot.step's runs
    return n / (time.perf_counter() - t0)


def loop_steps_per_second(seconds: float) -> tuple[float, float]:
    scene = build_scene()
    robot = SimRobot(scene)
    tactile = TactileSensor(scene)
    logger = PoseLogger(robot, 120.0)
    with WristCamera(scene) as wrist:
        robot.add_periodic(5.0, lambda _t: (wrist.rgb(), tactile.read()))
        logger.start()
        n = int(seconds / robot.dt)
        t0 = time.perf_counter()
        robot.step(n)
        wall = time.perf_counter() - t0
    logger.stop()
    return n / wall, seconds / wall


def render_ms(headless: bool, frames: int = 40) -> float:
    scene = build_scene()
    m = scene.model
    if not headless:  # MuJoCo's defaults
        m.vis.quality.offsamples = 4
        m.vis.quality.shadowsize = 4096
        m.light_castshadow[:] = 1
        m.mat_reflectance[:] = 0.2 if m.nmat else 0.0
    cam = WristCamera(scene)
    flags = cam._renderer.scene.flags
    if not headless:
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 1
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 1
    try:
        cam.rgb()  # warm-up: first frame compiles shaders
        t0 = time.perf_counter()
        for _ in range(frames):
            cam.rgb()
        return (time.perf_counter() - t0) / frames * 1e3
    finally:
        cam.close()


def mesh_render_ms(render_meshes: bool, frames: int = 40) -> tuple[float, float]:
    """Milliseconds per wrist frame and per scene-camera capture (depth and masks)."""
    scene = build_scene(SceneConfig(render_meshes=render_meshes))
    with WristCamera(scene) as wrist, SceneCamera(scene, np.random.default_rng(0)) as cam:
        wrist.rgb()
        cam.capture(rgb=False)
        t0 = time.perf_counter()
        for _ in range(frames):
            wrist.rgb()
        t1 = time.perf_counter()
        for _ in range(frames // 4):
            cam.capture(rgb=False)
        t2 = time.perf_counter()
    return (t1 - t0) / frames * 1e3, (t2 - t1) / (frames // 4) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="simulated seconds per run")
    args = parser.parse_args()
    raw = raw_steps_per_second(args.seconds)
    loop, realtime = loop_steps_per_second(args.seconds)
    print(f"raw mj_step:                {raw:8.0f} steps/s  ({1e6 / raw:.0f} us/step)")
    print(f"controller+sensors in loop: {loop:8.0f} steps/s  ({1e6 / loop:.0f} us/step)")
    print(f"ratio loop/raw:             {loop / raw:8.2f}   real-time factor {realtime:.1f}x")
    fast = render_ms(True)
    slow = render_ms(False)
    print(f"wrist 128x128 render, headless settings: {fast:6.2f} ms/frame")
    print(f"wrist 128x128 render, MuJoCo defaults:   {slow:6.2f} ms/frame")
    print(f"ratio default/headless:                  {slow / fast:6.1f}x")
    wrist_mesh, scene_mesh = mesh_render_ms(True)
    wrist_prim, scene_prim = mesh_render_ms(False)
    print(f"wrist frame, render meshes / primitives:  {wrist_mesh:6.2f} / {wrist_prim:6.2f} ms")
    print(f"scene capture, render meshes / primitives: {scene_mesh:5.1f} / {scene_prim:5.1f} ms")
    print(
        f"ratio primitives/meshes: wrist {wrist_prim / wrist_mesh:.1f}x, "
        f"scene {scene_prim / scene_mesh:.1f}x"
    )


if __name__ == "__main__":
    main()
