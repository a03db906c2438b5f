"""CCG+TR on scene variants it was not tuned on: interventions, misses and TR give-ups.

Collects ``--episodes`` episodes (in memory) on each variant and seed: the corners of the
range a user would try (4 to 12 slots, 30 to 60 mm pitch, plates 0.18 to 0.28 m and 0.2 to
0.8 kg) and a 6-slot rack with two plates of different sizes side by side. Prints a Markdown
table with a row per variant and seed (and each variant's total over the seeds), the
episodes each plate gave, then every intervention's reason.

    python benchmarks/scene_variants.py --episodes 16 --seeds 0-4 --workers 2
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from collections import Counter
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

from pvp.collection.ablation import run_variant  # noqa: E402
from pvp.collection.config import CollectionConfig  # noqa: E402
from pvp.collection.result import CycleResult  # noqa: E402
from pvp.collection.run import RunStats, check_episodes  # noqa: E402
from pvp.errors import ConfigError  # noqa: E402
from pvp.executor import LocalPool, check_workers, in_order  # noqa: E402
from pvp.sim.config import DEFAULT_PLATES, DishRackConfig, SceneConfig  # noqa: E402


def _plates(diameter: float, mass: float):
    return tuple(dataclasses.replace(p, diameter=diameter, mass=mass) for p in DEFAULT_PLATES)


VARIANTS: dict[str, DishRackConfig] = {
    "default (10 slots, 40 mm)": DishRackConfig(),
    "4 slots, 60 mm": DishRackConfig(num_slots=4, slot_pitch=0.06, plate_slots=(0, 1, 2, 3)),
    "12 slots, 30 mm": DishRackConfig(num_slots=12, slot_pitch=0.03, plate_slots=(0, 4, 7, 11)),
    "6 slots, 40 mm, side by side": DishRackConfig(num_slots=6, plate_slots=(0, 2, 3, 5)),
    "plates 0.18 m, 0.2 kg": DishRackConfig(plates=_plates(0.18, 0.2)),
    "plates 0.28 m, 0.8 kg": DishRackConfig(plates=_plates(0.28, 0.8)),
}


@dataclass(frozen=True)
class Counts:
    """One variant's counts on one seed."""

    episodes: int
    stopped: str
    interventions: int
    misses: int
    gave_up: int
    per_plate: tuple[tuple[str, int], ...]
    reasons: tuple[str, ...]  # one line per intervention

    def __add__(self, other: Counts) -> Counts:
        plates = Counter(dict(self.per_plate)) + Counter(dict(other.per_plate))
        return Counts(
            self.episodes + other.episodes,
            self.stopped or other.stopped,
            self.interventions + other.interventions,
            self.misses + other.misses,
            self.gave_up + other.gave_up,
            tuple((n, plates[n]) for n, _ in self.per_plate),
            self.reasons + other.reasons,
        )


def measure(job: tuple[str, int, int]) -> Counts:
    """``(variant, seed, episodes)``: the variant's counts from that many episodes of CCG+TR
    (or from the cycles before the run stopped, when it could not finish)."""
    name, seed, episodes = job
    rack = VARIANTS[name]
    cfg = CollectionConfig(ablation="ccg+tr", seed=seed, scene=SceneConfig(rack=rack))
    outcomes: Counter[str] = Counter()
    gave_up = 0
    per_plate: Counter[str] = Counter({p.name: 0 for p in rack.plates})
    reasons: list[str] = []

    def count(result: CycleResult, _stats: RunStats) -> None:
        nonlocal gave_up
        outcomes[result.outcome] += 1
        if result.outcome == "intervention":
            plate = result.object_name or "no plate"
            reasons.append(f"- {name}, seed {seed}, cycle {result.cycle}, {plate}: {result.reason}")
        gave_up += result.reason.startswith("TR gave up")
        if result.object_name in per_plate:
            per_plate[result.object_name] += result.outcome == "success"

    row = run_variant(cfg, episodes, count)  # a variant that cannot finish is a result too
    plates = tuple((p.name, per_plate[p.name]) for p in rack.plates)
    interventions, misses = outcomes["intervention"], outcomes["miss"]
    return Counts(row.episodes, row.stopped, interventions, misses, gave_up, plates, tuple(reasons))


def table_row(name: str, seeds: str, c: Counts) -> str:
    got = f"{c.episodes}, then {c.stopped}" if c.stopped else str(c.episodes)
    plates = ", ".join(f"{n.removesuffix('_plate')} {k}" for n, k in c.per_plate)
    return f"| {name} | {seeds} | {got} | {c.interventions} | {c.misses} | {c.gave_up} | {plates} |"


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` or ``"0,2,5"`` (or a mix) as a list of seeds."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            seeds.extend(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise ValueError(f"--seeds must look like 0-4 or 0,2,5, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise ValueError(f"--seeds must name at least one seed >= 0, got {text!r}")
    return seeds


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--seeds", default="0", help="seeds, e.g. 0-4 or 0,2 (default 0)")
    p.add_argument("--workers", type=int, default=1, help="runs at once (default 1)")
    p.add_argument("--only", nargs="*", help="variants to run (substrings of their names)")
    args = p.parse_args()
    try:
        seeds = parse_seeds(args.seeds)
        check_workers(args.workers)
        check_episodes(args.episodes)
    except (ValueError, ConfigError) as exc:
        p.error(str(exc))
    names = [n for n in VARIANTS if not args.only or any(s in n for s in args.only)]
    jobs = [(name, seed, args.episodes) for name in names for seed in seeds]
    print(
        "| variant | seed | episodes | interventions | misses | TR gave up | episodes per plate |"
    )
    print("|---|---|---|---|---|---|---|")
    reasons: list[str] = []
    total: Counts | None = None
    with LocalPool(args.workers) as pool:
        results = in_order(pool.run(measure, jobs))
        for k, ((name, seed, _), counts) in enumerate(zip(jobs, results, strict=True)):
            print(table_row(name, str(seed), counts), flush=True)
            reasons.extend(counts.reasons)
            total = counts if k % len(seeds) == 0 else total + counts
            if len(seeds) > 1 and k % len(seeds) == len(seeds) - 1:
                print(table_row(name, "all", total), flush=True)
    print("\nInterventions:\n" + "\n".join(reasons) if reasons else "\nNo interventions.")


if __name__ == "__main__":
    main()
