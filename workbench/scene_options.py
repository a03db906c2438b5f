"""The dish-rack variant options (``--slots``, ``--pitch``, ``--plate``) of ``scene``,
``collect``, ``ablate`` and ``teach``, parsed into one typed :class:`SceneConfig`."""

from __future__ import annotations

import argparse
import math

from pvp.errors import ConfigError
from pvp.sim.config import DishRackConfig, SceneConfig, numbered_plates
from pvp.tasks import task_named


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    """Add the rack's variant options to a sub-command's parser."""
    rack = DishRackConfig()
    p.add_argument(
        "--slots",
        type=int,
        default=None,
        help=f"number of rack slots (dishrack; default {rack.num_slots})",
    )
    p.add_argument(
        "--pitch",
        type=float,
        default=None,
        metavar="METRES",
        help=f"distance between slot centres (dishrack; default {rack.slot_pitch})",
    )
    p.add_argument(
        "--plate",
        type=plate_size,
        action="append",
        default=None,
        metavar="DIAMETER:MASS",
        help="a plate of this diameter (m) and mass (kg), e.g. 0.22:0.35; repeat for more. "
        "Replaces the default plates: they are named plate_1, plate_2... and coloured green, "
        "blue, red, yellow, purple, orange, white, black, pink, brown, grey, teal in turn, and "
        "spread evenly across the slots",
    )


def plate_size(text: str) -> tuple[float, float]:
    """``--plate DIAMETER:MASS``: two finite numbers, metres and kilograms."""
    diameter, sep, mass = text.partition(":")
    try:
        size = (float(diameter), float(mass))
    except ValueError:
        size = None
    if not sep or size is None or not all(math.isfinite(v) for v in size):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not DIAMETER:MASS in metres and kilograms, e.g. --plate 0.22:0.35"
        )
    return size


def scene_config(args: argparse.Namespace, task: str) -> SceneConfig:
    """The scene the options describe: the default rack with what they change.

    Raises:
        ConfigError: An option is given for a task without a rack, or the rack it describes
            is not valid (the message names the limit and the fix).
    """
    options = {"--slots": args.slots, "--pitch": args.pitch, "--plate": args.plate}
    given = [name for name, value in options.items() if value is not None]
    if not task_named(task).has_rack:
        if given:
            raise ConfigError(
                f"{', '.join(given)} set the dish rack; --task {task} has no rack: leave "
                f"{'it' if len(given) == 1 else 'them'} out"
            )
        return SceneConfig(task=task)
    if args.slots is not None and args.slots < 1:
        raise ConfigError(f"--slots must be a positive integer (got {args.slots})")
    if args.pitch is not None and not args.pitch > 0:
        raise ConfigError(f"--pitch must be a positive distance in metres (got {args.pitch})")
    default = DishRackConfig()
    rack = DishRackConfig(
        num_slots=default.num_slots if args.slots is None else args.slots,
        slot_pitch=default.slot_pitch if args.pitch is None else args.pitch,
        plates=default.plates if args.plate is None else numbered_plates(args.plate),
    )
    return SceneConfig(task=task, rack=rack)


def describe_rack(rack: DishRackConfig) -> str:
    """One line naming a rack variant: its slots, pitch and plates with their slots."""
    plates = ", ".join(
        f"{p.name} {p.diameter:.2f} m {p.mass:.2f} kg in slot_{s}"
        for p, s in zip(rack.plates, rack.plate_slots, strict=True)
    )
    return f"{rack.num_slots} slots at {rack.slot_pitch:.3f} m; {plates}"
