"""Where a PvP cycle's physics goes, phase by phase.

Collects ``--episodes`` episodes on one worker in this process and splits each cycle into its
phases: back to the scan pose, grasp planning, the grasp (approach, close, TR), the retrieval,
the executed place, the placement test, and the rest (resets, re-standing, writing). For each
phase it prints simulated and wall seconds per cycle, wall time per physics step, and, sampled
at 100 Hz of sim time, the contacts, constraint rows, Newton iterations and kinematic trees
awake (the arm is one tree, each plate another). Wall time counts all a phase does, not only
its steps: the place also renders the wrist camera's frames. A phase whose steps are dear is
one where bodies are in contact; where only the arm moves, the sleeping plates cost nothing.

    python benchmarks/collect_phases.py --episodes 16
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
from pvp.collection.config import CollectionConfig  # noqa: E402
from pvp.collection.run import collect  # noqa: E402

# (module, function) of each phase; each is looked up on its module at call time.
PHASES = (
    (start_mod, "to_scan_pose"),
    (start_mod, "plan_grasp"),
    (start_mod, "execute_grasp"),
    (start_mod, "retrieve"),
    (cycle_mod, "execute_actions"),
    (cycle_mod, "check_placement"),
)
OTHER = "the rest (resets, writing)"
SAMPLE_HZ = 100.0


class PhaseClock:
    """Charges sim time and wall time to the phase running now, and samples its contacts."""

    def __init__(self) -> None:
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

    def attach(self, collector) -> None:
        """Watch the collector's simulation: its clock and, at ``SAMPLE_HZ``, its contacts."""
        self.data = collector.robot.data
        self.timestep = collector.robot.dt
        self._sim0, self._wall0 = self.data.time, time.perf_counter()
        collector.robot.add_periodic(SAMPLE_HZ, self._sample)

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


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--ablation", default="ccg+tr")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    clock = PhaseClock()
    for module, name in PHASES:
        clock.wrap(module, name)
    cfg = CollectionConfig(ablation=args.ablation, seed=args.seed)
    with TemporaryDirectory() as folder:
        t0 = time.perf_counter()
        stats = collect(cfg, args.episodes, Path(folder) / "phases.hdf5", on_start=clock.attach)
        clock.finish()
        wall = time.perf_counter() - t0
    report(clock, stats.cycles, wall)


if __name__ == "__main__":
    main()
