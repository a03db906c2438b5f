"""CCG+TR on scene variants it was not tuned on: interventions, misses and TR give-ups.

Collects ``--episodes`` episodes (in memory) on each variant: the corners of the range a user
would try (4 to 12 slots, 30 to 60 mm pitch, plates 0.18 to 0.28 m and 0.2 to 0.8 kg) and a
6-slot rack with two plates of different sizes side by side. Prints a Markdown table with the
episodes each plate gave, then every intervention's reason.

    python benchmarks/scene_variants.py --episodes 16
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from collections import Counter

os.environ.setdefault("MUJOCO_GL", "egl")

from pvp.collection.ablation import run_variant  # noqa: E402
from pvp.collection.config import CollectionConfig  # noqa: E402
from pvp.collection.result import CycleResult  # noqa: E402
from pvp.collection.run import RunStats  # noqa: E402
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


def run(name: str, rack: DishRackConfig, episodes: int, seed: int, interventions: list[str]) -> str:
    """One table row: the variant's counts from ``episodes`` episodes of CCG+TR (or from the
    cycles before the run stopped, when it could not finish); appends a line per intervention
    to ``interventions``."""
    cfg = CollectionConfig(ablation="ccg+tr", seed=seed, scene=SceneConfig(rack=rack))
    outcomes: Counter[str] = Counter()
    gave_up = 0
    per_plate: Counter[str] = Counter({p.name: 0 for p in rack.plates})

    def count(result: CycleResult, _stats: RunStats) -> None:
        nonlocal gave_up
        outcomes[result.outcome] += 1
        if result.outcome == "intervention":
            plate = result.object_name or "no plate"
            interventions.append(f"- {name}, cycle {result.cycle}, {plate}: {result.reason}")
        gave_up += result.reason.startswith("TR gave up")
        if result.object_name in per_plate:
            per_plate[result.object_name] += result.outcome == "success"

    row = run_variant(cfg, episodes, count)  # a variant that cannot finish is a result too
    got = f"{row.episodes}, then {row.stopped}" if row.stopped else str(row.episodes)
    plates = ", ".join(f"{n.removesuffix('_plate')} {k}" for n, k in per_plate.items())
    failures, misses = outcomes["intervention"], outcomes["miss"]
    return f"| {name} | {got} | {failures} | {misses} | {gave_up} | {plates} |"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--only", nargs="*", help="variants to run (substrings of their names)")
    args = p.parse_args()
    print("| variant | episodes | interventions | misses | TR gave up | episodes per plate |")
    print("|---|---|---|---|---|---|")
    interventions: list[str] = []
    for name, rack in VARIANTS.items():
        if args.only and not any(s in name for s in args.only):
            continue
        print(run(name, rack, args.episodes, args.seed, interventions), flush=True)
    print(
        "\nInterventions:\n" + "\n".join(interventions) if interventions else "\nNo interventions."
    )


if __name__ == "__main__":
    main()
