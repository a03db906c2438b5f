"""Rack variants: derived plate layouts, the real limits of a rack, numbered plates, and
plates that stand in their slots across the range a user would try."""

from __future__ import annotations

import itertools

import mujoco
import numpy as np
import pytest

from pvp.errors import ConfigError
from pvp.grasping.query import select_objects
from pvp.sim.config import (
    DEFAULT_PLATES,
    PLATE_PALETTE,
    RACK_TINE_RADIUS,
    DishRackConfig,
    PlateSpec,
    SceneConfig,
    min_slot_pitch,
    numbered_plates,
    spread_slots,
)
from pvp.sim.placement import placement_status
from pvp.sim.robot import SimRobot
from pvp.sim.scene import build_scene

# The range a user would try: 4 to 12 slots, pitch from the smallest that fits to 60 mm,
# plates 0.18 to 0.28 m across and 0.2 to 0.8 kg.
SLOTS = range(4, 13)
DIAMETERS = (0.18, 0.2, 0.22, 0.25, 0.28)
MASSES = (0.2, 0.35, 0.5, 0.8)
LEAST_PITCH = np.ceil(min_slot_pitch(PlateSpec("p", "c", (1, 1, 1, 1))) * 1000) / 1000


def test_spread_slots_keeps_the_default_layout_and_spreads_evenly() -> None:
    assert spread_slots(4, 10) == (0, 3, 6, 9)  # the rack's layout before it was derived
    assert spread_slots(1, 7) == (3,)  # one plate: the middle slot
    assert spread_slots(5, 5) == (0, 1, 2, 3, 4)
    for plates, slots in itertools.product(range(1, 14), range(1, 25)):
        if plates > slots:
            continue
        layout = spread_slots(plates, slots)
        assert len(set(layout)) == plates, (plates, slots)
        assert all(0 <= s < slots for s in layout) and list(layout) == sorted(layout)
        if plates > 1:
            assert (layout[0], layout[-1]) == (0, slots - 1)
            gaps = np.diff(layout)
            assert gaps.max() - gaps.min() <= 1, (plates, slots, layout)  # even


def test_the_default_rack_still_has_its_plates_in_0_3_6_9() -> None:
    assert DishRackConfig().plate_slots == (0, 3, 6, 9)


@pytest.mark.parametrize("num_slots", SLOTS)
def test_derived_layouts_validate_across_the_range_a_user_would_try(num_slots: int) -> None:
    pitches = np.round(np.arange(LEAST_PITCH, 0.0601, 0.005), 3)
    for pitch, diameter, mass in itertools.product(pitches, DIAMETERS, MASSES):
        for count in (1, num_slots // 2, num_slots):
            rack = DishRackConfig(
                num_slots=num_slots,
                slot_pitch=float(pitch),
                plates=numbered_plates([(diameter, mass)] * count),
            )
            assert len(set(rack.plate_slots)) == count
            assert all(0 <= s < num_slots for s in rack.plate_slots)


def test_explicit_plate_slots_still_win_over_the_derived_ones() -> None:
    rack = DishRackConfig(num_slots=5, plates=DEFAULT_PLATES[:2], plate_slots=(4, 1))
    assert rack.plate_slots == (4, 1)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: DishRackConfig(num_slots=3), "4 plates do not fit in 3 slots"),
        (
            lambda: DishRackConfig(plates=numbered_plates([(0.2, 0.3)] * 7), num_slots=6),
            "use at least --slots 7",
        ),
        (lambda: DishRackConfig(slot_pitch=0.024), "the smallest pitch that fits it is 0.025 m"),
        (lambda: DishRackConfig(slot_pitch=0.0), "more than the tines'"),
        (lambda: DishRackConfig(slot_pitch=0.13), "at most 0.12 m"),
        (lambda: DishRackConfig(num_slots=24), "use at most 23 slots"),
        (lambda: DishRackConfig(plate_slots=(0, 1, 1, 2)), "two plates share a slot"),
    ],
)
def test_the_limits_of_a_rack_are_one_line_errors(make, message) -> None:
    with pytest.raises(ConfigError, match=message) as err:
        make()
    assert "\n" not in str(err.value)


def test_the_smallest_pitch_is_set_by_the_thickest_rim() -> None:
    thin, thick = (PlateSpec(f"p{r}", "c", (1, 1, 1, 1), rim_radius=r) for r in (0.004, 0.01))
    assert min_slot_pitch(thick) - min_slot_pitch(thin) == pytest.approx(2 * (0.01 - 0.004))
    assert min_slot_pitch(thin) > 2 * thin.rim_radius + 2 * RACK_TINE_RADIUS  # and clearance
    DishRackConfig(plates=(thin,), slot_pitch=0.019)  # fits the thin plate
    with pytest.raises(ConfigError, match=r"too narrow for p0\.01 .* 0\.031 m"):
        DishRackConfig(plates=(thin, thick), slot_pitch=0.03)


def test_numbered_plates_have_names_and_colours_a_query_matches() -> None:
    plates = numbered_plates([(0.2, 0.3), (0.25, 0.5), (0.18, 0.2)] + [(0.22, 0.35)] * 10)
    assert [p.name for p in plates[:3]] == ["plate_1", "plate_2", "plate_3"]
    assert [p.colour for p in plates[:3]] == ["green", "blue", "red"]
    assert (plates[1].diameter, plates[1].mass) == (0.25, 0.5)
    assert plates[12].colour == PLATE_PALETTE[0][0] and plates[12].name == "plate_13"
    default = PlateSpec("d", "c", (1, 1, 1, 1))
    assert {(p.friction, p.rim_radius) for p in plates} == {(default.friction, default.rim_radius)}
    scene_objects = build_scene(
        SceneConfig(rack=DishRackConfig(num_slots=4, plates=numbered_plates([(0.2, 0.3)] * 4)))
    ).objects.values()
    assert [o.name for o in select_objects("yellow plate", scene_objects)] == ["plate_4"]
    assert [o.name for o in select_objects("plate_2", scene_objects)] == ["plate_2"]
    assert len(select_objects("plates", scene_objects)) == 4
    with pytest.raises(ConfigError, match="plate_2: diameter must be in"):
        numbered_plates([(0.2, 0.3), (0.5, 0.3)])


def _deepest_plate_penetration(scene) -> float:
    """Deepest contact of a plate with anything, in the pose the plates are built in."""
    m = scene.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    plate_geoms = np.flatnonzero(scene.geom_object_index >= 0)
    depth = [
        -float(d.contact.dist[i])
        for i in range(d.ncon)
        if d.contact.geom1[i] in plate_geoms or d.contact.geom2[i] in plate_geoms
    ]
    return max([0.0, *depth])


VARIANTS = {
    "4 heavy large plates at the smallest pitch": (4, LEAST_PITCH, [(0.28, 0.8)] * 4),
    "12 slots at 60 mm, light small plates": (12, 0.06, [(0.18, 0.2)] * 6),
    "6 slots at the smallest pitch, mixed": (6, LEAST_PITCH, [(0.18, 0.2), (0.28, 0.8)] * 3),
    "the default rack": (10, 0.04, None),
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_plates_of_a_variant_start_clear_of_the_tines_and_stand_in_their_slots(variant) -> None:
    num_slots, pitch, sizes = VARIANTS[variant]
    plates = DEFAULT_PLATES if sizes is None else numbered_plates(sizes)
    rack = DishRackConfig(num_slots=num_slots, slot_pitch=pitch, plates=plates)
    scene = build_scene(SceneConfig(rack=rack))
    # A plate built inside a tine is pushed out by the solver, in a narrow rack into the
    # next slot; every plate starts clear (soft contacts allow a fraction of a millimetre).
    assert _deepest_plate_penetration(scene) < 0.001
    SimRobot(scene).wait(0.3)  # after the build's settle: they stay
    for plate, slot in zip(rack.plates, rack.plate_slots, strict=True):
        status = placement_status(scene, plate.name)
        assert status.success and status.target == f"slot_{slot}", (plate.name, status)
        speed = np.linalg.norm(scene.data.cvel[scene.model.body(plate.name).id][3:])
        assert speed < 0.01, f"{plate.name} still moves at {speed:.3f} m/s"
