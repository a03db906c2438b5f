"""Where a PvP cycle's physics goes, phase by phase.

Collects ``--episodes`` episodes on one worker in this process and splits each cycle into its
phases: back to the scan pose, grasp planning, the grasp (approach, close, TR), the retrieval,
the executed place, the placement test, and the rest (resets, re-standing, writing). For each
phase it prints simulated and wall seconds per cycle, wall time per physics step, and, sampled
at 100 Hz of sim time, the contacts, constraint rows, Newton iterations and kinematic trees
awake (the arm is one tree, each plate another). Wall time counts all a phase does, not only
its steps: the place also renders the wrist camera's frames. A phase whose steps are dear is
one where bodies are in contact; where only the arm moves, the sleeping plates cost nothing.

With ``--stages`` it also splits each phase's physics step into MuJoCo's stages: at each
sample it copies the simulation and times, on the copy (three times, keeping the fastest),
a whole step, the position stage (kinematics, collision, the inertia matrix and
the constraint rows with their projection), the collision alone, and the forward dynamics
with and without the no-slip solver. Timing the copies slows the run, so the wall columns
then read high. From the whole step's cost it prints what the steps alone take of a cycle;
a copy just made is in the cache, so its step reads somewhat below the step in the loop
that ``collect_speed.py`` times.

    python benchmarks/collect_phases.py --episodes 16 [--stages]
"""

from __future__ import annotations

import argparse
import os
import time
from collections import Counter, defaultdict
from pathlib import Path
from tempfile import TemporaryDirectory

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

import pvp.collection.cycle as cycle_mod  # noqa: E402
import pvp.collection.start as start_mod  # noqa: E402
import pvp.sim.world as sim_world_mod  # noqa: E402
from pvp.collection.config import CollectionConfig  # noqa: E402
from pvp.collection.run import collect  # noqa: E402

# (module, function) of each phase; each is looked up on its module at call time.
PHASES = (
    (start_mod, "to_scan_pose"),
    (start_mod, "plan_grasp"),
    (start_mod, "execute_grasp"),
    (start_mod, "retrieve"),
    (cycle_mod, "execute_actions"),
    (sim_world_mod, "check_placement"),  # the cycle's world.judge
)
OTHER = "the rest (resets, writing)"
SAMPLE_HZ = 100.0
STAGES = (
    "kinematics",
    "collision",
    "inertia and constraint rows",
    "the solver and the rest",
    "no-slip",
    "whole step",
)


class StageTimer:
    """Times a physics step's stages on a copy of the simulation, so the run is undisturbed."""

    def __init__(self, model: mujoco.MjModel, reps: int = 3) -> None:
        self.model, self.reps = model, reps
        self.scratch = mujoco.MjData(model)
        self.seconds: defaultdict[str, Counter[str]] = defaultdict(Counter)
        self.timed: Counter[str] = Counter()

    def sample(self, phase: str, data: mujoco.MjData) -> None:
        """Time each call ``reps`` times from ``data``'s state, keep each one's fastest (the
        others were interrupted) and charge the stages to ``phase``."""
        fastest = {key: min(runs) for key, runs in self._time_calls(data).items()}
        for stage, seconds in _stages(fastest).items():
            self.seconds[phase][stage] += seconds
        self.timed[phase] += 1

    def _timed(self, data: mujoco.MjData, *calls) -> float:
        mujoco.mj_copyData(self.scratch, self.model, data)
        t0 = time.perf_counter()
        for call in calls:
            call(self.model, self.scratch)
        return time.perf_counter() - t0

    def _time_calls(self, data: mujoco.MjData) -> defaultdict[str, list[float]]:
        runs: defaultdict[str, list[float]] = defaultdict(list)
        kinematics = (mujoco.mj_kinematics, mujoco.mj_comPos)
        for _ in range(self.reps):
            runs["step"].append(self._timed(data, mujoco.mj_step))
            runs["position"].append(self._timed(data, mujoco.mj_fwdPosition))
            runs["kinematics"].append(self._timed(data, *kinematics))
            runs["collision"].append(self._timed(data, *kinematics, mujoco.mj_collision))
            runs["forward"].append(self._timed(data, mujoco.mj_forward))
            noslip, self.model.opt.noslip_iterations = self.model.opt.noslip_iterations, 0
            try:
                runs["without no-slip"].append(self._timed(data, mujoco.mj_forward))
            finally:
                self.model.opt.noslip_iterations = noslip
        return runs


def _stages(t: dict[str, float]) -> dict[str, float]:
    """Each stage's time from the calls' times (the calls nest: each stage is a difference)."""
    noslip = t["forward"] - t["without no-slip"]
    return {
        "kinematics": t["kinematics"],
        "collision": t["collision"] - t["kinematics"],
        "inertia and constraint rows": t["position"] - t["collision"],
        "the solver and the rest": t["step"] - t["position"] - noslip,
        "no-slip": noslip,
        "whole step": t["step"],
    }


class PhaseClock:
    """Charges sim time and wall time to the phase running now, and samples its contacts."""

    def __init__(self, stages: bool = False) -> None:
        self.time_stages = stages
        self.stages: StageTimer | None = None
        self.phase = OTHER
        self.sim: Counter[str] = Counter()
        self.wall: Counter[str] = Counter()
        self.samples: defaultdict[str, Counter[str]] = defaultdict(Counter)
        self.data: mujoco.MjData | None = None

    def wrap(self, module, name: str) -> None:
        """Replace ``module.name`` by a version that charges its time to ``name``."""
        fn = getattr(module, name)

        def timed(*args, **kwargs):
            outer, self.phase = self.phase, name
            self._charge(outer)
            try:
                return fn(*args, **kwargs)
            finally:
                self._charge(name)
                self.phase = outer

        setattr(module, name, timed)

    def attach(self, bundle) -> None:
        """Watch the bundle's simulation: its clock and, at ``SAMPLE_HZ``, its contacts."""
        self.data = bundle.robot.data
        self.timestep = bundle.robot.dt
        if self.time_stages:
            self.stages = StageTimer(bundle.robot.model)
        self._sim0, self._wall0 = self.data.time, time.perf_counter()
        bundle.robot.add_periodic(SAMPLE_HZ, self._sample)

    def finish(self) -> None:
        """Charge the time since the last phase change to the phase running now."""
        self._charge(self.phase)

    def _charge(self, phase: str) -> None:
        if self.data is None:
            return
        sim, wall = self.data.time, time.perf_counter()
        # A reset rewinds the clock: only time that moved forward is charged.
        self.sim[phase] += max(0.0, sim - self._sim0)
        self.wall[phase] += wall - self._wall0
        self._sim0, self._wall0 = sim, wall

    def _sample(self, _now: float) -> None:
        d, s = self.data, self.samples[self.phase]
        s["n"] += 1
        s["contacts"] += d.ncon
        s["rows"] += d.nefc
        s["iterations"] += int(d.solver_niter[0])
        s["awake"] += int(d.ntree_awake)
        if self.stages is not None:
            self.stages.sample(self.phase, d)


def report(clock: PhaseClock, cycles: int, wall: float) -> None:
    """Print the phases as a Markdown table, per cycle."""
    start_up = wall - sum(clock.wall.values())
    print(f"{cycles} cycles, {wall:.1f} s, of which {start_up:.1f} s before the first cycle")
    print(
        "| phase | sim s / cycle | wall s / cycle | share of wall | us per step "
        "| contacts | constraint rows | Newton iterations | trees awake |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for phase in [name for _, name in PHASES] + [OTHER]:
        steps, s = round(clock.sim[phase] / clock.timestep), clock.samples[phase]
        per_step = f"{1e6 * clock.wall[phase] / steps:.0f}" if steps else "-"
        n = max(s["n"], 1)
        sampled = " | ".join(
            f"{s[key] / n:.1f}" if s["n"] else "-"
            for key in ("contacts", "rows", "iterations", "awake")
        )
        print(
            f"| {phase} | {clock.sim[phase] / cycles:.2f} | {clock.wall[phase] / cycles:.3f} "
            f"| {100 * clock.wall[phase] / wall:.0f} % | {per_step} | {sampled} |"
        )


def report_stages(clock: PhaseClock, stages: StageTimer, cycles: int, wall: float) -> None:
    """Print each stepping phase's step split into MuJoCo's stages as a Markdown table, and
    how much of a cycle the steps alone take."""
    print("| phase | " + " | ".join(f"{stage}, us" for stage in STAGES) + " |")
    print("|---" * (len(STAGES) + 1) + "|")
    stepping = 0.0
    for phase in [name for _, name in PHASES]:
        n = stages.timed[phase]
        if not n:
            continue
        spent = stages.seconds[phase]
        cells = " | ".join(
            f"{1e6 * spent[stage] / n:.0f} ({100 * spent[stage] / spent['whole step']:.0f} %)"
            for stage in STAGES
        )
        print(f"| {phase} | {cells} |")
        stepping += clock.sim[phase] / clock.timestep * spent["whole step"] / n
    print(
        f"\nThe physics steps alone, at their cost on the copies: {stepping / cycles:.2f} s a "
        f"cycle, of a cycle's {wall / cycles:.2f} s wall time with the timing (less without it)."
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--ablation", default="ccg+tr")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--stages", action="store_true", help="split the steps into their stages")
    args = p.parse_args()
    clock = PhaseClock(stages=args.stages)
    for module, name in PHASES:
        clock.wrap(module, name)
    cfg = CollectionConfig(ablation=args.ablation, seed=args.seed)
    with TemporaryDirectory() as folder:
        t0 = time.perf_counter()
        stats = collect(cfg, args.episodes, Path(folder) / "phases.hdf5", on_start=clock.attach)
        clock.finish()
        wall = time.perf_counter() - t0
    report(clock, stats.cycles, wall)
    if clock.stages is not None:
        print()
        report_stages(clock, clock.stages, stats.cycles, wall)


if __name__ == "__main__":
    main()
