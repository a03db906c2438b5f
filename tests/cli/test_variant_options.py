"""The rack variant and coverage options parse into the same typed settings everywhere."""

from __future__ import annotations

import pytest

from pvp.sim.config import DEFAULT_PLATES, DishRackConfig, SceneConfig
from workbench.cli import build_parser
from workbench.cli.collect import collection_config
from workbench.cli.teach import pick_up_config
from workbench.scene_options import describe_rack, plate_size, scene_config

COMMANDS = {
    "scene": ["scene", "--out", "x"],
    "collect": ["collect", "--out", "x.hdf5"],
    "ablate": ["ablate", "robustness"],
    "teach": ["teach", "--simulated", "--out", "x.hdf5"],
}
VARIANT = ["--slots", "6", "--pitch", "0.05", "--plate", "0.2:0.3", "--plate", "0.28:0.8"]


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_parses_the_variant_into_one_scene_config(command: str) -> None:
    args = build_parser().parse_args([*COMMANDS[command], *VARIANT])
    scene = scene_config(args, args.task)
    rack = scene.rack
    assert (rack.num_slots, rack.slot_pitch) == (6, 0.05)
    assert [(p.name, p.colour, p.diameter, p.mass) for p in rack.plates] == [
        ("plate_1", "green", 0.2, 0.3),
        ("plate_2", "blue", 0.28, 0.8),
    ]
    assert rack.plate_slots == (0, 5)  # spread across the rack


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_without_the_options_every_command_has_the_default_scene(command: str) -> None:
    args = build_parser().parse_args(COMMANDS[command])
    assert scene_config(args, args.task) == SceneConfig()


def test_one_option_changes_only_what_it_names() -> None:
    parse = build_parser().parse_args
    assert scene_config(parse(["collect", "--out", "x", "--slots", "12"]), "dishrack").rack == (
        DishRackConfig(num_slots=12)
    )
    rack = scene_config(parse(["collect", "--out", "x", "--pitch", "0.03"]), "dishrack").rack
    assert rack.plates == DEFAULT_PLATES and rack.slot_pitch == 0.03 and rack.num_slots == 10


def test_plate_sizes_parse_as_metres_and_kilograms() -> None:
    assert plate_size("0.22:0.35") == (0.22, 0.35)
    assert plate_size(" .2 : 1 ") == (0.2, 1.0)


@pytest.mark.parametrize("command", ["collect", "ablate", "teach"])
def test_coverage_options_reach_the_collection_config(command: str) -> None:
    parse = build_parser().parse_args
    settings = pick_up_config if command == "teach" else collection_config
    default = settings(parse(COMMANDS[command]))
    assert (default.schedule, default.shuffle_every) == ("round-robin", 0)
    args = parse([*COMMANDS[command], "--schedule", "best", "--shuffle-every", "8", *VARIANT])
    cfg = settings(args)
    assert (cfg.schedule, cfg.shuffle_every) == ("best", 8)
    assert cfg.scene == scene_config(args, "dishrack")


def test_the_rack_is_described_in_one_line() -> None:
    line = describe_rack(DishRackConfig(num_slots=5, plates=DEFAULT_PLATES[:2]))
    assert line == (
        "5 slots at 0.040 m; green_plate 0.22 m 0.32 kg in slot_0, "
        "blue_plate 0.24 m 0.40 kg in slot_4"
    )
