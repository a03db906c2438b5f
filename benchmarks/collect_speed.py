"""Collection speed: episodes per minute, and where the time goes.

Collects ``--episodes`` PvP episodes into a scratch file once per worker count in
``--workers`` and prints episodes per minute for each and the speed-up over one worker (the
baseline in the same run). The one-worker run, in this process, also splits its wall time into
``mj_step`` (the physics, with the impedance controller that runs inside it as MuJoCo's
control callback), rendering (wrist frames and scene captures), grasp planning, and the rest
(hooks, motion planning and loop code), and prints loop time per physics step over
``mj_step`` time per step.

    python benchmarks/collect_speed.py --episodes 48 --workers 1,2

``--sleep-baseline`` first collects the same episodes on one worker with bodies at rest kept
awake (``PhysicsConfig(sleep=False)``) and prints the speed-up of sleeping over it;
``--render-baseline`` does the same with the plates and the rack drawn as their primitives
(``SceneConfig(render_meshes=False)``).

Fewer episodes are not representative: TR's misses come in runs, which a short run may catch
or miss entirely.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
from timing import StepTimer, Timer  # noqa: E402  (benchmarks/ is the script folder)

import pvp.collection.start as start_mod  # noqa: E402
from pvp.collection.config import CollectionConfig  # noqa: E402
from pvp.collection.run import collect  # noqa: E402
from pvp.executor import LocalPool  # noqa: E402
from pvp.sim import sensors  # noqa: E402
from pvp.sim.config import PhysicsConfig  # noqa: E402

TARGET_PER_MINUTE = 100.0  # with two workers on a two-core machine


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=48)
    p.add_argument("--workers", default="1,2", help="worker counts, e.g. 1,2 (1 comes first)")
    p.add_argument("--ablation", default="ccg+tr")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--sleep-baseline", action="store_true", help="also time one worker without sleeping"
    )
    p.add_argument(
        "--render-baseline",
        action="store_true",
        help="also time one worker drawing the primitives instead of render meshes",
    )
    args = p.parse_args()
    counts = sorted({int(w) for w in args.workers.split(",")})
    cfg = CollectionConfig(ablation=args.ablation, seed=args.seed)
    rates = {}
    baselines = {
        "without sleeping": (args.sleep_baseline, {"physics": PhysicsConfig(sleep=False)}),
        "drawing the primitives": (args.render_baseline, {"render_meshes": False}),
    }
    with tempfile.TemporaryDirectory() as folder:
        for k, (label, (wanted, change)) in enumerate(baselines.items()):
            if wanted:
                print(f"{label}:")
                scene = dataclasses.replace(cfg.scene, **change)
                out = Path(folder) / f"baseline{k}.hdf5"
                rates[label] = _one_worker(
                    dataclasses.replace(cfg, scene=scene), args.episodes, out
                )
        for workers in counts:
            out = Path(folder) / f"workers{workers}.hdf5"
            run = _one_worker if workers == 1 else _pooled
            rates[workers] = run(cfg, args.episodes, out, workers)
    for label in baselines:
        rate = rates.pop(label, None)
        if rate is not None and 1 in rates:
            print(
                f"1 worker {label}: {rate:.1f} episodes/min; the default: speed-up "
                f"{rates[1] / rate:.2f}"
            )
    for workers, rate in rates.items():
        line = f"{workers} workers: {rate:.1f} episodes/min"
        if 1 in rates and workers > 1:
            line += f", speed-up {rate / rates[1]:.2f} over one worker"
        print(f"{line}; target {TARGET_PER_MINUTE:.0f}/min: ratio {rate / TARGET_PER_MINUTE:.2f}")
    print(f"  load average {os.getloadavg()[0]:.2f} (other work on the cores slows every count)")


def _pooled(cfg: CollectionConfig, episodes: int, out: Path, workers: int) -> float:
    t0 = time.perf_counter()
    with LocalPool(workers) as pool:
        stats = collect(cfg, episodes, out, executor=pool)
    wall = time.perf_counter() - t0
    print(f"{workers} workers: {stats.episodes} episodes in {stats.cycles} cycles, {wall:.1f} s")
    return stats.episodes / (wall / 60.0)


def _one_worker(cfg: CollectionConfig, episodes: int, out: Path, workers: int = 1) -> float:
    """Collect in this process with every phase timed; print the split; episodes per minute."""
    originals = (mujoco.mj_step, sensors._Camera.rgb, sensors.SceneCamera.capture)
    plan_grasp = start_mod.plan_grasp
    try:
        return _timed(cfg, episodes, out)
    finally:  # a second timed run wraps the functions themselves, not these timers
        mujoco.mj_step, sensors._Camera.rgb, sensors.SceneCamera.capture = originals
        start_mod.plan_grasp = plan_grasp


def _timed(cfg: CollectionConfig, episodes: int, out: Path) -> float:
    step = StepTimer(mujoco.mj_step)
    mujoco.mj_step = step  # robot.py looks it up on the module at call time
    render = Timer(sensors._Camera.rgb)
    sensors._Camera.rgb = lambda self: render(self)
    capture = Timer(sensors.SceneCamera.capture)
    sensors.SceneCamera.capture = lambda self, *a, **k: capture(self, *a, **k)
    plan = Timer(start_mod.plan_grasp)
    start_mod.plan_grasp = plan  # the pick-up looks it up on its module at call time
    t0 = time.perf_counter()
    stats = collect(cfg, episodes, out)
    wall = time.perf_counter() - t0
    rendering = render.seconds + capture.seconds
    ours = wall - step.seconds - rendering - plan.seconds
    print(f"1 worker: {stats.episodes} episodes in {stats.cycles} cycles, {wall:.1f} s")
    for label, sec in (
        ("mj_step, the controller inside it", step.seconds),
        ("our code (hooks, motions, loop, writing)", ours),
        ("rendering (wrist + scene camera)", rendering),
        ("grasp planning", plan.seconds),
    ):
        print(f"  {label:44s} {sec:7.1f} s  {100 * sec / wall:5.1f} %")
    print(f"  grasp plans: {plan.calls}, {1e3 * plan.seconds / max(plan.calls, 1):.0f} ms each")
    us_step = 1e6 * step.seconds / max(step.steps, 1)
    us_loop = 1e6 * (step.seconds + ours) / max(step.steps, 1)
    print(
        f"  per physics step: mj_step {us_step:.0f} us, with our code {us_loop:.0f} us "
        f"(ratio {us_loop / us_step:.2f}); {step.steps} steps in {step.calls} runs"
    )
    return stats.episodes / (wall / 60.0)


if __name__ == "__main__":
    main()
