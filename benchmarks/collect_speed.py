"""Collection speed: episodes per minute, and where the time goes.

Runs ``--episodes`` PvP episodes (in memory) and splits the wall time into ``mj_step`` (the
physics), rendering (wrist frames and scene captures), grasp planning, and the rest (our
controller, hooks and loop code). The baseline in the same run is ``mj_step`` alone: the
printed ratio is loop time per physics step over ``mj_step`` time per step.

    python benchmarks/collect_speed.py --episodes 48

Fewer episodes are not representative: TR's misses come in runs, which a short run may catch
or miss entirely.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
from timing import Timer  # noqa: E402  (benchmarks/ is the script folder)

import pvp.collection.start as start_mod  # noqa: E402
from pvp.collection.config import CollectionConfig  # noqa: E402
from pvp.collection.cycle import Collector  # noqa: E402
from pvp.sim import sensors  # noqa: E402

TARGET_PER_MINUTE = 128 / 5.0  # the collection target: 128 episodes in under 5 minutes


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=48)
    p.add_argument("--ablation", default="ccg+tr")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    step = Timer(mujoco.mj_step)
    mujoco.mj_step = step  # robot.py looks it up on the module at call time
    render = Timer(sensors._Camera.rgb)
    sensors._Camera.rgb = lambda self: render(self)
    capture = Timer(sensors.SceneCamera.capture)
    sensors.SceneCamera.capture = lambda self, *a, **k: capture(self, *a, **k)
    plan = Timer(start_mod.plan_grasp)
    start_mod.plan_grasp = plan  # the pick-up looks it up on its module at call time

    cfg = CollectionConfig(ablation=args.ablation, seed=args.seed)
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    episodes = cycles = 0
    with Collector(cfg) as c:
        while episodes < args.episodes:
            r = c.run_cycle()
            cycles += 1
            episodes += r.outcome == "success"
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    planning = plan.seconds
    rendering = render.seconds + capture.seconds
    ours = wall - step.seconds - rendering - planning
    per_min = episodes / (wall / 60.0)
    print(f"{episodes} episodes in {cycles} cycles, {wall:.1f} s wall: {per_min:.1f} episodes/min")
    print(
        f"  target {TARGET_PER_MINUTE:.1f}/min (128 in 5 min): "
        f"ratio {per_min / TARGET_PER_MINUTE:.2f}"
    )
    # CPU time of this process: what the run costs when nothing else competes for the cores
    # (wall time above includes waiting for them; load average shows how busy they were).
    per_min_cpu = episodes / (cpu / 60.0)
    print(
        f"  CPU time {cpu:.1f} s: {per_min_cpu:.1f} episodes per CPU-minute "
        f"(ratio {per_min_cpu / TARGET_PER_MINUTE:.2f}); load average {os.getloadavg()[0]:.2f}"
    )
    for label, sec in (
        ("mj_step", step.seconds),
        ("our code (controller, hooks, loop)", ours),
        ("rendering (wrist + scene camera)", rendering),
        ("grasp planning", planning),
    ):
        print(f"  {label:36s} {sec:7.1f} s  {100 * sec / wall:5.1f} %")
    us_step = 1e6 * step.seconds / max(step.calls, 1)
    us_loop = 1e6 * (step.seconds + ours) / max(step.calls, 1)
    print(
        f"  per physics step: mj_step {us_step:.0f} us, with our code {us_loop:.0f} us "
        f"(ratio {us_loop / us_step:.2f}); {step.calls} steps"
    )


if __name__ == "__main__":
    main()
